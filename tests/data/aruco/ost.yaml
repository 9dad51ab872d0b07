# ROS camera_calibration (ost.yaml) form of the intrinsics stated in README.md beside this file
image_width: 1280
image_height: 960
camera_name: fiducials_test
camera_matrix:
  rows: 3
  cols: 3
  data: [1006.126, 0.0, 655.864, 0.0, 1004.015, 490.614, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.13497, -0.23359, 0.00066970, 0.0048467, 0.0]

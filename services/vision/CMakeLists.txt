tandem_service(vision SOURCES marker_pose.cpp marker_tracker.cpp node.cpp LIBS tandem_camera_lib)

add_library(tandem_common
  src/config.cpp
  src/status.cpp
  src/loop_host.cpp
  src/live_host.cpp
  src/service_main.cpp
  src/log_io.cpp
  src/cli.cpp
  src/arm_kinematics.cpp)
target_include_directories(tandem_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tandem_common PUBLIC tandem_lcmtypes Eigen3::Eigen yaml-cpp spdlog::spdlog CLI11::CLI11)

# camera model and calibration files, for the vision-stage services and tools
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
set_source_files_properties(src/cli.cpp PROPERTIES COMPILE_DEFINITIONS TANDEM_VERSION="${PROJECT_VERSION}")
add_library(tandem_camera_model src/camera_model.cpp src/cell_geometry.cpp)
target_include_directories(tandem_camera_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tandem_camera_model PUBLIC tandem_common ${OpenCV_LIBS})
target_include_directories(tandem_camera_model SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# the text of every lcmtypes/*.lcm compiled in, for the generic decoder (lcm_schema.cpp)
file(GLOB tandem_lcm_files CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/lcmtypes/*.lcm)
set(lcm_sources "// generated from lcmtypes/*.lcm by common/CMakeLists.txt\n#include <cstddef>\n")
string(APPEND lcm_sources "namespace tandem::lcm_schema {\nextern const char* const kTypeSources[];\n")
string(APPEND lcm_sources "extern const size_t kTypeSourceCount;\nconst char* const kTypeSources[] = {\n")
list(LENGTH tandem_lcm_files lcm_count)
foreach(f ${tandem_lcm_files})
  file(READ ${f} text)
  string(APPEND lcm_sources "R\"tandemlcm(${text})tandemlcm\",\n")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${f})
endforeach()
string(APPEND lcm_sources "};\nconst size_t kTypeSourceCount = ${lcm_count};\n}  // namespace tandem::lcm_schema\n")
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/lcm_type_sources.cpp CONTENT "${lcm_sources}")

add_library(tandem_common
  src/config.cpp
  src/status.cpp
  src/loop_host.cpp
  src/live_host.cpp
  src/host_base.cpp
  src/service_main.cpp
  src/log_io.cpp
  src/cli.cpp
  src/process_memory.cpp
  src/arm_kinematics.cpp
  src/lcm_schema.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/lcm_type_sources.cpp)
target_include_directories(tandem_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# --version: the project version and the git revision, refreshed at every build
add_custom_target(tandem_version_header
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/tandem_version.hpp
          -DVERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/cmake/WriteVersion.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/tandem_version.hpp)
add_dependencies(tandem_common tandem_version_header)
target_include_directories(tandem_common PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(tandem_common PUBLIC tandem_lcmtypes Eigen3::Eigen yaml-cpp spdlog::spdlog CLI11::CLI11 Threads::Threads)

# camera model and calibration files, for the vision-stage services and tools
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
add_library(tandem_camera_model src/camera_model.cpp src/cell_geometry.cpp)
target_include_directories(tandem_camera_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# not imgcodecs and videoio: with their ~240 libraries they cost ~0.1 s at every start; the
# camera loads them in a module on first use (services/camera/media.hpp)
target_link_libraries(tandem_camera_model PUBLIC tandem_common opencv_core opencv_imgproc opencv_calib3d opencv_aruco)
target_include_directories(tandem_camera_model SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

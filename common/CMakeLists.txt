add_library(tandem_common
  src/config.cpp
  src/status.cpp
  src/loop_host.cpp
  src/live_host.cpp
  src/service_main.cpp
  src/log_io.cpp)
target_include_directories(tandem_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tandem_common PUBLIC tandem_lcmtypes Eigen3::Eigen yaml-cpp spdlog::spdlog CLI11::CLI11)

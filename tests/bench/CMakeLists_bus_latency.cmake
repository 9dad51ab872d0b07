# Live-bus latency benchmark (tandem_bus_latency, run by tools/bench_bus_latency.sh): included from
# tests/CMakeLists.txt. Benchmarks only, not a ctest: its figures depend on the machine's load.
if(TANDEM_BUILD_BENCHMARKS)
  find_package(Threads REQUIRED)
  set(_bus_latency_dir ${CMAKE_CURRENT_LIST_DIR}/bus_latency)
  add_executable(tandem_bus_relay ${_bus_latency_dir}/relay_main.cpp)
  target_link_libraries(tandem_bus_relay PRIVATE PkgConfig::LCM CLI11::CLI11)
  # bus_latency_main.cpp: EKF_STATE -> ROBOT_POSITION; chain_latency.cpp: --chain, IMU -> ARM_COMMAND
  add_executable(tandem_bus_latency ${_bus_latency_dir}/bus_latency_main.cpp ${_bus_latency_dir}/chain_latency.cpp)
  target_link_libraries(tandem_bus_latency PRIVATE tandem_common Threads::Threads)
  target_compile_definitions(tandem_bus_latency PRIVATE TANDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  # the harness starts the relay (and, when built, the services under test) from its own bin directory
  add_dependencies(tandem_bus_latency tandem_bus_relay)
  foreach(_service tandem_switcher tandem_ekf tandem_arm_control)
    if(TARGET ${_service})
      add_dependencies(tandem_bus_latency ${_service})
    endif()
  endforeach()
endif()

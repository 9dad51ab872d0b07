find_package(Catch2 REQUIRED)
include(Catch)

function(tandem_test_executable target)
  add_executable(${target} main.cpp ${ARGN})
  target_link_libraries(${target} PRIVATE tandem_offline tandem_calibration Catch2::Catch2)
  target_compile_definitions(${target} PRIVATE
    TANDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}" TANDEM_TEST_OUT="${CMAKE_BINARY_DIR}/test_out"
    TANDEM_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
endfunction()
# a test's time limit; a sanitizer build runs 2-5x slower, so its limits are 4x
function(tandem_test_timeout test seconds)
  if(TANDEM_SANITIZE)
    math(EXPR seconds "${seconds} * 4")
  endif()
  set_tests_properties(${test} PROPERTIES TIMEOUT ${seconds})
endfunction()
function(tandem_catch_tests target prefix)
  tandem_test_executable(${target} ${ARGN})
  # --warn NoTests: a ctest entry whose name matches no test case fails instead of passing empty
  catch_discover_tests(${target} TEST_PREFIX "${prefix}: " EXTRA_ARGS --warn NoTests)
endfunction()

# cores, one file per core
tandem_catch_tests(tandem_unit_tests unit
  test_ekf_filter.cpp test_config.cpp test_models.cpp test_loop_host.cpp test_log_io.cpp test_vision.cpp
  test_switcher.cpp test_eval_switching.cpp test_arm_control.cpp test_bounded_decode.cpp test_log_tools.cpp
  test_marvelmind.cpp test_marvelmind_source.cpp test_marvelmind_recording.cpp test_live_host.cpp test_ur_rtde.cpp)
# the acceptance figures on the simulated cell in simulated time
tandem_catch_tests(tandem_sim_tests sim test_acceptance_sim.cpp test_vision_accuracy.cpp test_vision_cell.cpp test_calibration.cpp
  test_arm_cell.cpp
  test_camera_sources.cpp test_renderer.cpp test_switching_cell.cpp test_time_sanity.cpp)
# replay determinism and regression on the committed live recording
tandem_catch_tests(tandem_replay_tests replay test_replay.cpp)

# the EKF over a drawn family of scenarios it was not tuned on (tests/ekf_family)
add_library(tandem_ekf_family_lib STATIC ekf_family/scenario.cpp ekf_family/reference_kf.cpp ekf_family/family.cpp)
target_include_directories(tandem_ekf_family_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/ekf_family)
target_link_libraries(tandem_ekf_family_lib PUBLIC tandem_ekf_lib tandem_ultrasonic_lib)
add_executable(tandem_ekf_family ekf_family/family_main.cpp)
target_link_libraries(tandem_ekf_family PRIVATE tandem_ekf_family_lib)
target_compile_definitions(tandem_ekf_family PRIVATE TANDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
tandem_catch_tests(tandem_family_tests family test_ekf_family.cpp)
target_link_libraries(tandem_family_tests PRIVATE tandem_ekf_family_lib)

# bus tests start real executables: one ctest inside a private network namespace
tandem_test_executable(tandem_bus_tests test_bus.cpp)
add_dependencies(tandem_bus_tests tandem_ekf tandem_imu tandem_ultrasonic tandem_sim_world tandem_wheel_odometry
  tandem_camera tandem_vision tandem_switcher tandem_arm)
add_test(NAME bus_services_on_lcm_in_netns
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh $<TARGET_FILE:tandem_bus_tests>)
set_tests_properties(bus_services_on_lcm_in_netns PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(bus_services_on_lcm_in_netns 120)

# the Marvelmind serial source through a pseudo-terminal: the real service and the EKF on the bus
tandem_test_executable(tandem_bus_marvelmind_tests test_bus_marvelmind.cpp)
add_dependencies(tandem_bus_marvelmind_tests tandem_ultrasonic tandem_ekf)
add_test(NAME bus_marvelmind_pty_in_netns
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh $<TARGET_FILE:tandem_bus_marvelmind_tests>)
set_tests_properties(bus_marvelmind_pty_in_netns PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(bus_marvelmind_pty_in_netns 60)

# the hardening findings, each message that once froze, crashed or stalled a service, on the bus
tandem_test_executable(tandem_bus_hardening_tests test_bus_hardening.cpp)
add_dependencies(tandem_bus_hardening_tests tandem_ekf tandem_imu tandem_ultrasonic tandem_sim_world
  tandem_wheel_odometry tandem_camera tandem_vision tandem_arm_control tandem_status)
add_test(NAME bus_hardening_findings_in_netns
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh $<TARGET_FILE:tandem_bus_hardening_tests>)
set_tests_properties(bus_hardening_findings_in_netns PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(bus_hardening_findings_in_netns 180)

# the whole cell under supervisord on the live bus: vision killed, the switch to the EKF and back
tandem_test_executable(tandem_supervised_cell_tests test_supervised_cell.cpp)
add_dependencies(tandem_supervised_cell_tests tandem_ekf tandem_imu tandem_ultrasonic tandem_sim_world
  tandem_wheel_odometry tandem_camera tandem_vision tandem_switcher tandem_arm tandem_arm_control tandem_check_config)
add_test(NAME supervisor_kills_in_the_whole_cell
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh $<TARGET_FILE:tandem_supervised_cell_tests>)
set_tests_properties(supervisor_kills_in_the_whole_cell PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(supervisor_kills_in_the_whole_cell 180)

if(TANDEM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(tandem_bench bench/bench_main.cpp bench/bench_vision.cpp bench/bench_switcher.cpp)
  target_link_libraries(tandem_bench PRIVATE tandem_offline tandem_ekf_family_lib benchmark::benchmark)
  target_compile_definitions(tandem_bench PRIVATE TANDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  # the replay benchmark and its read-only baseline run and print their side-by-side line (no timed assert)
  add_test(NAME bench_replay_beside_read_only
    COMMAND tandem_bench --benchmark_filter=BM_Replay --benchmark_min_time=0.05)
  set_tests_properties(bench_replay_beside_read_only PROPERTIES
    PASS_REGULAR_EXPRESSION "% of the read speed" FAIL_REGULAR_EXPRESSION "ERROR OCCURRED")
  # AprilTag 3 (Debian's libapriltag-dev) only as the vision benchmark's peer; optional
  find_path(APRILTAG_INCLUDE_DIR apriltag/apriltag.h)
  find_library(APRILTAG_LIBRARY apriltag)
  set(expect_apriltag "")
  if(APRILTAG_INCLUDE_DIR AND APRILTAG_LIBRARY)
    target_compile_definitions(tandem_bench PRIVATE TANDEM_HAVE_APRILTAG)
    target_link_libraries(tandem_bench PRIVATE ${APRILTAG_LIBRARY})
    set(expect_apriltag 1)
  else()
    message(STATUS "libapriltag not found: the vision benchmark runs without its AprilTag 3 peer")
  endif()
  add_test(NAME vision_benchmarks_run COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bench/run_vision_bench_smoke.sh
    $<TARGET_FILE:tandem_bench>)
  set_tests_properties(vision_benchmarks_run PROPERTIES ENVIRONMENT "TANDEM_EXPECT_APRILTAG=${expect_apriltag}")
  tandem_test_timeout(vision_benchmarks_run 300)
endif()

# libFuzzer targets (clang-14): guarded decode of every lcmtype, the log reader, the config
# loader; a short smoke run here, longer ones with tests/fuzz/run_fuzzers.sh BUILD SECONDS
add_test(NAME fuzz_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzzers.sh ${CMAKE_BINARY_DIR} 5)
tandem_test_timeout(fuzz_smoke 240)

# every subcommand of tools/tandem as a person runs it: help, usage errors, data safety
add_test(NAME cli_every_subcommand COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh ${CMAKE_BINARY_DIR})
tandem_test_timeout(cli_every_subcommand 120)

add_test(NAME supervisor_restarts_crashed_service
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh ${CMAKE_CURRENT_SOURCE_DIR}/test_supervisor.sh ${CMAKE_BINARY_DIR})
set_tests_properties(supervisor_restarts_crashed_service PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(supervisor_restarts_crashed_service 90)

# tandem experiment --live: the shortest experiment with bus services (convergence, 12 s + 16 s in
# real time) under supervisord, recorded by lcm-logger and evaluated as in simulated time
add_test(NAME experiment_live_convergence_in_netns
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh ${CMAKE_CURRENT_SOURCE_DIR}/live_experiment_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(experiment_live_convergence_in_netns PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(experiment_live_convergence_in_netns 150)

# arm kinematics (common/arm_kinematics): unit tests and the IK benchmark
include(${CMAKE_CURRENT_SOURCE_DIR}/kinematics_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists_bus_latency.cmake)

# docs/config.md regenerated from the loader and compared (a stale or undocumented key fails)
add_test(NAME config_reference_current COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/config_reference_check.sh ${CMAKE_BINARY_DIR})

# the hardware profile (the real cell on two hosts) loads for each host's services
add_test(NAME config_hardware_profile_loads
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hardware_profile_check.sh ${CMAKE_BINARY_DIR})

# the two-host cell: two network namespaces joined by a veth pair (ttl=1), the sensors on one, the
# EKF, switch and arm on the other; the whole chain across the link, then the link cut: fail-safe
add_test(NAME two_hosts_over_veth_failsafe_on_cut
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/two_host_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(two_hosts_over_veth_failsafe_on_cut PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(two_hosts_over_veth_failsafe_on_cut 120)

# the regression net: every log in logs/ replayed through the current services within its
# expected metrics (deterministic: twice, identical); a deliberately worsened parameter fails it;
# --update rewrites values only
add_test(NAME regress_all_logs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regress_check.sh ${CMAKE_BINARY_DIR} all)
add_test(NAME regress_catches_worsened_parameters
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regress_check.sh ${CMAKE_BINARY_DIR} worsened)
add_test(NAME regress_update_keeps_tolerances
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regress_check.sh ${CMAKE_BINARY_DIR} update)
set_tests_properties(regress_all_logs regress_catches_worsened_parameters regress_update_keeps_tolerances
  PROPERTIES TIMEOUT 60)

# every C++ file as .clang-format says
add_test(NAME clang_format_clean COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/format_check.sh)

# the Python types and the pure-Python log reader against the C++ reader, on the live recording
find_program(TANDEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(TANDEM_PYTHON3 python3)
add_test(NAME python_log_reader_and_types
  COMMAND ${TANDEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_python_lcmlog.py ${CMAKE_BINARY_DIR})
# bash completion of tools/tandem: subcommands, config's words, flags from --help, files
add_test(NAME cli_bash_completion
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_completion.sh ${CMAKE_SOURCE_DIR}/tools/tandem.bash-completion
  ${CMAKE_SOURCE_DIR}/tools/tandem)
set_tests_properties(cli_bash_completion PROPERTIES ENVIRONMENT "TANDEM_BUILD=${CMAKE_BINARY_DIR}")
# the programs start without OpenCV's videoio and imgcodecs (the camera loads them on first use)
# (every installed program: cmake/Install.cmake lists them)
add_test(NAME startup_libraries
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/startup_libraries_check.sh ${CMAKE_BINARY_DIR} ${service_programs} ${tool_programs})
# cmake --install into a scratch prefix, used from outside the checkout, find_package(tandem)
add_test(NAME install_prefix_used_outside_checkout COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(install_prefix_used_outside_checkout PROPERTIES TIMEOUT 300 LABELS install)
# the .deb: cpack, dpkg -i, use, dpkg -r leaving nothing; installs a package, so only with
# TANDEM_PACKAGE_TEST=1 in the environment (skipped otherwise)
add_test(NAME package_deb_install_use_remove COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(package_deb_install_use_remove PROPERTIES TIMEOUT 600 LABELS package RUN_SERIAL TRUE
  SKIP_RETURN_CODE 77 ENVIRONMENT CTEST_RUN=1)

# the arm's source: ur_rtde against a fake UR controller on loopback (RTDE + script port), the
# bus in a private network namespace: handshake, exact state, servoj rate, watchdog, reconnect
tandem_test_executable(tandem_ur_rtde_bus_tests test_ur_rtde_bus.cpp fake_ur_controller.cpp)
add_dependencies(tandem_ur_rtde_bus_tests tandem_arm)
add_test(NAME bus_ur_rtde_against_fake_controller_in_netns
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/netns.sh $<TARGET_FILE:tandem_ur_rtde_bus_tests>)
set_tests_properties(bus_ur_rtde_against_fake_controller_in_netns PROPERTIES RUN_SERIAL TRUE)
tandem_test_timeout(bus_ur_rtde_against_fake_controller_in_netns 120)

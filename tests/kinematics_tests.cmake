# arm kinematics (common/arm_kinematics): unit tests, and the IK benchmark when benchmarks are built
tandem_catch_tests(tandem_kinematics_tests unit test_arm_kinematics.cpp)
if(TARGET tandem_bench)
  target_sources(tandem_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_kinematics.cpp)
endif()

find_package(Catch2 REQUIRED)
include(Catch)

add_executable(tandem_unit_tests main.cpp test_ekf_filter.cpp test_acceptance_sim.cpp)
target_link_libraries(tandem_unit_tests PRIVATE tandem_offline Catch2::Catch2)
target_compile_definitions(tandem_unit_tests PRIVATE
  TANDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}" TANDEM_TEST_OUT="${CMAKE_BINARY_DIR}/test_out")
catch_discover_tests(tandem_unit_tests TEST_PREFIX "unit: ")

# Another project that uses the tandem messages through the installed CMake package
# (tests/install_test.sh and tests/package_test.sh configure it against an install).
cmake_minimum_required(VERSION 3.18)
project(tandem_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(tandem 0.1 CONFIG REQUIRED)
message(STATUS "tandem ${tandem_VERSION} from ${tandem_DIR}")
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE tandem::lcmtypes)

cmake_minimum_required(VERSION 3.18)
project(tandem VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_compile_options(-Wall -Wextra -Wpedantic -Wno-unused-parameter)
# LCM 1.3.1 encodes and decodes doubles through int64_t pointers (lcm_coretypes.h): with strict
# aliasing GCC -O2 drops the decoded values. Every target that touches lcm types needs this.
add_compile_options(-fno-strict-aliasing)

# -DTANDEM_SANITIZE=address,undefined: the whole build (and so the whole ctest suite) under the
# sanitizers; -DTANDEM_WERROR=ON: warnings are errors (CI)
set(TANDEM_SANITIZE "" CACHE STRING "sanitizers for every target, e.g. address,undefined")
if(TANDEM_SANITIZE)
  add_compile_options(-fsanitize=${TANDEM_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${TANDEM_SANITIZE})
  if(TANDEM_SANITIZE MATCHES "undefined")
    # GCC 12's vptr check breaks LCM 1.3.1's subscription callbacks (lcm-cpp-impl.hpp cb_func): a
    # 25-line program that subscribes and handles one message reports "does not point to an object
    # of type LCMMHSubscription" and then crashes in the handler; it runs clean with every other
    # check, and with ASan alone. So UBSan here is everything but vptr.
    add_compile_options(-fno-sanitize=vptr)
  endif()
endif()
option(TANDEM_WERROR "Treat warnings as errors" OFF)
if(TANDEM_WERROR)
  add_compile_options(-Werror)
endif()

option(TANDEM_BUILD_TESTS "Build the Catch2 tests" ON)
option(TANDEM_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(TANDEM_BUILD_JAVA "Build the lcm-spy types jar" ON)

find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)

include(GNUInstallDirs)
include(cmake/LcmTypes.cmake)
tandem_lcm_types(tandem_lcmtypes ${CMAKE_SOURCE_DIR}/lcmtypes)

add_subdirectory(common)
add_subdirectory(services)
add_subdirectory(tools)

# cmake --install and the .deb (cpack): README, "Install, package, Python"
include(cmake/Install.cmake)
include(cmake/Package.cmake)

if(TANDEM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

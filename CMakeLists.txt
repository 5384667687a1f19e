cmake_minimum_required(VERSION 3.25)
project(calbench VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Nothing of ours is a shared-library API. Hidden visibility also keeps our
# (sanitised, unoptimised) instances of Eigen templates from pre-empting the
# ones inside libceres.so, whose allocations they must not free.
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(CALBENCH_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CALBENCH_BENCHMARKS "Build the Google Benchmark programs" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Every dependency comes from a Debian -dev package; nothing is downloaded.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(tl-expected REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(GTest REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
if(CALBENCH_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

include(cmake/CalbenchTarget.cmake)

add_subdirectory(core)
add_subdirectory(calib)
add_subdirectory(devices)
add_subdirectory(reports)
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)
if(CALBENCH_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

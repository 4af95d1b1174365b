cmake_minimum_required(VERSION 3.25)
project(sculptbench VERSION 0.1.0 DESCRIPTION "Haptic stereoscopic shape-modeling workbench"
        LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SCULPTBENCH_WERROR "Treat warnings as errors (on in CI)" OFF)
option(SCULPTBENCH_TSAN "Build with ThreadSanitizer" OFF)
option(SCULPTBENCH_ASAN "Build with AddressSanitizer and UBSan" OFF)
option(SCULPTBENCH_TESTS "Build the tests" ON)
option(SCULPTBENCH_BENCHMARKS "Build the Google Benchmark kernels" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Sanitizers)
include(Dependencies)
include(Warnings)

# Module libraries. The order and the target_link_libraries calls inside each folder are the
# arrows of DESIGN.md: app -> {render, modeling, calibration, haptics}, calibration -> haptics.
add_subdirectory(haptics)
add_subdirectory(calibration)
add_subdirectory(modeling)
add_subdirectory(shaders)
add_subdirectory(render)
add_subdirectory(app)

if(SCULPTBENCH_TESTS)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(SCULPTBENCH_BENCHMARKS)
  add_subdirectory(bench)
endif()

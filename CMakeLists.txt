cmake_minimum_required(VERSION 3.18)
project(agv_core LANGUAGES CXX)

# One version source, pyproject.toml: the wheel build gets it as SKBUILD_PROJECT_VERSION, the
# plain-cmake build (ctest) reads the [project] table's `version = "..."` line itself.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(AGV_VERSION "${SKBUILD_PROJECT_VERSION}")
else()
  set(AGV_PYPROJECT "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${AGV_PYPROJECT}")
  file(STRINGS "${AGV_PYPROJECT}" agv_version_line REGEX "^version = \"[^\"]+\"" LIMIT_COUNT 1)
  string(REGEX REPLACE "^version = \"([^\"]+)\".*" "\\1" AGV_VERSION "${agv_version_line}")
  if(NOT AGV_VERSION)
    message(FATAL_ERROR "no `version = \"...\"` line in ${AGV_PYPROJECT}")
  endif()
endif()

option(AGV_BUILD_TESTS "Build the GoogleTest unit tests of the C++ core" ON)
option(AGV_BUILD_PYTHON "Build the pybind11 module agv._core" ON)
# Default follows the tests: ON in the ctest build, OFF in the wheel (which sets AGV_BUILD_TESTS=OFF).
option(AGV_BUILD_EXAMPLES "Build the C++ examples in examples/cpp and run them under ctest"
       ${AGV_BUILD_TESTS})

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(OpenCV REQUIRED COMPONENTS core imgproc)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# The C++ core: no Python in it.
add_library(agv_core STATIC
  cpp/src/line/line_params.cpp
  cpp/src/line/line_analysis.cpp
  cpp/src/line/line_pipeline.cpp
  cpp/src/line/line_reference.cpp
  cpp/src/line/line_overlay.cpp
  cpp/src/control/pid.cpp
  cpp/src/arm/arm_kinematics.cpp
  cpp/src/version.cpp
)
target_include_directories(agv_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
target_link_libraries(agv_core PUBLIC ${OpenCV_LIBS} Eigen3::Eigen)
# No fused multiply-add contraction (GCC's default on aarch64): the same results on every machine.
target_compile_options(agv_core PRIVATE -Wall -Wextra -O3 -ffp-contract=off)
target_compile_definitions(agv_core PRIVATE AGV_VERSION="${AGV_VERSION}")

if(AGV_BUILD_PYTHON AND DEFINED SKBUILD)
  find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core
    cpp/bindings/module.cpp
    cpp/bindings/bind_line.cpp
    cpp/bindings/bind_control.cpp
    cpp/bindings/bind_arm.cpp
  )
  target_link_libraries(_core PRIVATE agv_core)
  install(TARGETS _core LIBRARY DESTINATION agv)
endif()

if(AGV_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_executable(agv_core_tests
    tests/cpp/test_line_pipeline.cpp
    tests/cpp/test_line_code_path.cpp
    tests/cpp/test_line_digest.cpp
    tests/cpp/test_pid.cpp
    tests/cpp/test_arm_kinematics.cpp
    tests/cpp/test_version.cpp
  )
  target_link_libraries(agv_core_tests PRIVATE agv_core GTest::gtest GTest::gtest_main)
  target_compile_options(agv_core_tests PRIVATE -Wall -Wextra)
  target_compile_definitions(agv_core_tests PRIVATE
    AGV_PYPROJECT_PATH="${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml")
  include(GoogleTest)
  gtest_discover_tests(agv_core_tests)
endif()

if(AGV_BUILD_EXAMPLES)
  enable_testing()
  foreach(example 01_line_pipeline 02_arm_ik)
    add_executable(example_${example} examples/cpp/${example}.cpp)
    target_link_libraries(example_${example} PRIVATE agv_core)
    target_compile_options(example_${example} PRIVATE -Wall -Wextra)
    add_test(NAME example_${example} COMMAND example_${example})
  endforeach()
endif()

cmake_minimum_required(VERSION 3.22)
project(fringe VERSION 0.1.0 DESCRIPTION "Fringe projection profilometry" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FRINGE_BUILD_TESTS "Build the unit tests" ON)
option(FRINGE_BUILD_BENCHMARKS "Build the Google Benchmark kernels" ON)
option(FRINGE_NATIVE "Optimise for the build machine's CPU (-march=native)" ON)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(embree 3 REQUIRED)
find_package(assimp REQUIRED)
# Mesh and cloud processing (mesh/ module only; the engine never links it).
find_package(Open3D REQUIRED)

# The folder of real captures that sits beside the repository (see README).
set(FRINGE_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data"
    CACHE PATH "Folder of real captures used by tests and benchmarks")

include(cmake/FringeHelpers.cmake)

if(FRINGE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(FRINGE_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

add_subdirectory(src/fringe)
add_subdirectory(apps/cli)
if(FRINGE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(FRINGE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Installed package: find_package(fringe) gives fringe::core, fringe::phase, ...
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/fringeConfig.cmake.in
  "${PROJECT_BINARY_DIR}/fringeConfig.cmake"
  INSTALL_DESTINATION lib/cmake/fringe)
write_basic_package_version_file("${PROJECT_BINARY_DIR}/fringeConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(EXPORT fringeTargets NAMESPACE fringe:: DESTINATION lib/cmake/fringe)
install(FILES "${PROJECT_BINARY_DIR}/fringeConfig.cmake"
              "${PROJECT_BINARY_DIR}/fringeConfigVersion.cmake"
        DESTINATION lib/cmake/fringe)

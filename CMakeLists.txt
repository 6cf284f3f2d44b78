cmake_minimum_required(VERSION 3.22)
project(vhmmt VERSION 0.1.0 LANGUAGES C CXX)

# Release by default, warnings on, executables in build/bin.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

option(VHMMT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VHMMT_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(VHMMT_TSAN "Build with ThreadSanitizer" OFF)
if(VHMMT_TSAN)
  add_compile_options(-fsanitize=thread -g)
  add_link_options(-fsanitize=thread)
endif()

# ---- dependencies (Debian 12 packages; tools/setup.sh installs them) ----
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(mujoco REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
find_package(octomap REQUIRED)
find_package(NLopt REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_program(LCM_GEN lcm-gen REQUIRED)
find_file(CONCURRENTQUEUE_H concurrentqueue/concurrentqueue.h REQUIRED)  # libconcurrentqueue-dev

# model files are found relative to the source tree unless VHMMT_MODEL_DIR is set at run time
set(VHMMT_SOURCE_DIR ${CMAKE_SOURCE_DIR})

# ---- one library per code folder; dependency order, no cycles ----
add_subdirectory(lcmtypes)     # vhmmt::lcmtypes (generated)
add_subdirectory(comm)         # vhmmt::comm
add_subdirectory(controllers)  # vhmmt::controllers  (Eigen, urdfdom; never MuJoCo)
add_subdirectory(sim)          # vhmmt::sim          (MuJoCo, OSMesa)
add_subdirectory(expert)       # vhmmt::expert
add_subdirectory(study)        # vhmmt::study        (batch user studies: scheduler, statistics, report)
add_subdirectory(chain)        # vhmmt::chain        (the teleoperation chain as stations)
add_subdirectory(operator)     # vhmmt::operator     (the simulated sonographer; never sim/)
add_subdirectory(regress)      # vhmmt::regress      (physics regression: cases, goldens, probes)
add_subdirectory(video)        # vhmmt::video        (videos replayed from run logs)
add_subdirectory(tools)        # the vhmmt CLI

if(VHMMT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(VHMMT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# libFuzzer targets, a separate CMake project built by tools/fuzz.sh with clang and
# -fsanitize=fuzzer,address,undefined into its own build directory (build-fuzz/). Only the
# sources the targets need are compiled (no MuJoCo, no rendering).
cmake_minimum_required(VERSION 3.18)
project(vhmmt_fuzz CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
get_filename_component(SRC ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_package(NLopt REQUIRED)
find_package(yaml-cpp REQUIRED)
find_program(LCM_GEN lcm-gen REQUIRED)

set(SAN -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O2)
file(GLOB LCM_FILES ${SRC}/lcmtypes/*.lcm)
set(LCM_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
add_custom_command(OUTPUT ${LCM_OUT}/stamp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${LCM_OUT}
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${LCM_OUT} ${LCM_FILES}
  COMMAND ${CMAKE_COMMAND} -E touch ${LCM_OUT}/stamp DEPENDS ${LCM_FILES})
add_custom_target(fuzz_lcmgen DEPENDS ${LCM_OUT}/stamp)

add_library(fuzz_core STATIC
  ${SRC}/comm/config.cpp ${SRC}/comm/validate.cpp ${SRC}/comm/delay_line.cpp ${SRC}/comm/lcm_log.cpp ${SRC}/comm/transport.cpp
  ${SRC}/sim/phantom.cpp ${SRC}/chain/spec.cpp ${SRC}/expert/compression.cpp
  ${SRC}/controllers/safety.cpp ${SRC}/controllers/joint_impedance.cpp ${SRC}/controllers/ik.cpp
  ${SRC}/controllers/kinematics.cpp ${SRC}/controllers/otg.cpp)
add_dependencies(fuzz_core fuzz_lcmgen)
# The numeric code (controllers, and the follower target that runs them) is built without the
# comparison tracing of -fsanitize=fuzzer: Eigen's fixed-size loops made trace-cmp ~40 % of the
# follower target's time, and comparisons of doubles are no guide to new inputs there. Edge
# coverage and both sanitizers stay. -O3: Eigen's fixed-size products inlined, so ASan checks far
# fewer temporaries and copies (Kinematics::forward was 63 % of the follower target at -O2; with
# the line below the target runs about 2x as many executions per CPU second).
set(NUMERIC_SRC ${SRC}/controllers/safety.cpp ${SRC}/controllers/joint_impedance.cpp
    ${SRC}/controllers/ik.cpp ${SRC}/controllers/kinematics.cpp ${SRC}/controllers/otg.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_follower.cpp)
set_source_files_properties(${NUMERIC_SRC} PROPERTIES COMPILE_OPTIONS "-fno-sanitize-coverage=trace-cmp;-O3")
# Kinematics (fixed-size Eigen products over the URDF's joint list, read-only after loading) is
# built without ASan (UBSan and coverage stay): forward kinematics was ~45 % of the follower
# target even at -O3, almost all of it ASan's checks of Eigen temporaries.
set_source_files_properties(${SRC}/controllers/kinematics.cpp PROPERTIES COMPILE_OPTIONS
                            "-fno-sanitize-coverage=trace-cmp;-O3;-fno-sanitize=address")
target_include_directories(fuzz_core PUBLIC ${SRC} ${LCM_OUT})
target_compile_definitions(fuzz_core PUBLIC VHMMT_SOURCE_DIR="${SRC}")
target_compile_options(fuzz_core PUBLIC ${SAN} -fsanitize=fuzzer-no-link)
target_link_libraries(fuzz_core PUBLIC Eigen3::Eigen PkgConfig::URDFDOM PkgConfig::LCM yaml-cpp
                      NLopt::nlopt Threads::Threads)
foreach(t lcm lcmlog config follower scenario phantom)
  add_executable(fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE fuzz_core)
  target_link_options(fuzz_${t} PRIVATE ${SAN} -fsanitize=fuzzer)
endforeach()
# the seed writer (plain executable, no fuzzer main): build-fuzz/make_seeds tests/fuzz/corpus
add_executable(make_seeds ${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.cpp)
add_dependencies(make_seeds fuzz_lcmgen)
target_include_directories(make_seeds PRIVATE ${SRC} ${LCM_OUT})
target_link_libraries(make_seeds PRIVATE PkgConfig::LCM Eigen3::Eigen)

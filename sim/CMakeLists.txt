# vhmmt::sim — MuJoCo world, libfranka-like Robot, offscreen rendering, RGB-D camera,
# ultrasound simulator, phantom.
file(GLOB SIM_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_sim ${SIM_SRC})
target_include_directories(vhmmt_sim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_sim PUBLIC vhmmt::comm vhmmt::controllers mujoco::mujoco
                      PkgConfig::OSMESA ${OpenCV_LIBS} Eigen3::Eigen)
add_library(vhmmt::sim ALIAS vhmmt_sim)
# The ultrasound simulator's per-scatterer loops (sim/ultrasound.cpp) must auto-vectorise: square
# roots without errno and if-converted selects (nothing in the file reads errno or FP traps).
# No contraction of a * b + c into FMA: its loops are compiled for several instruction sets
# (target_clones), and only the AVX-512 clone could fuse, so images would depend on the CPU.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(ultrasound.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
endif()

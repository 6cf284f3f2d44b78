# vhmmt::sim — MuJoCo world, libfranka-like Robot, offscreen rendering, RGB-D camera,
# ultrasound simulator, phantom.
file(GLOB SIM_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_sim ${SIM_SRC})
target_include_directories(vhmmt_sim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_sim PUBLIC vhmmt::comm vhmmt::controllers mujoco::mujoco
                      PkgConfig::OSMESA ${OpenCV_LIBS} Eigen3::Eigen)
add_library(vhmmt::sim ALIAS vhmmt_sim)

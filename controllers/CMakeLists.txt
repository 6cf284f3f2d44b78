# vhmmt::controllers — kinematics from the URDF, IK, trajectory generation, impedance control,
# safety, follower state machine. Eigen + urdfdom (+ NLopt): never MuJoCo.
file(GLOB CTRL_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_controllers ${CTRL_SRC})
target_include_directories(vhmmt_controllers PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_controllers PUBLIC Eigen3::Eigen PkgConfig::URDFDOM Threads::Threads
                      PRIVATE NLopt::nlopt)
add_library(vhmmt::controllers ALIAS vhmmt_controllers)

# vhmmt::expert — haptic device model, point-cloud virtual fixture, sweep volume and reslicing,
# teleoperation mapping and calibration, console, operator model, scan task.
file(GLOB EXPERT_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_expert ${EXPERT_SRC})
target_include_directories(vhmmt_expert PUBLIC ${CMAKE_SOURCE_DIR} ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(vhmmt_expert PUBLIC vhmmt::comm vhmmt::controllers ${OCTOMAP_LIBRARIES}
                      ${OpenCV_LIBS} Eigen3::Eigen)
add_library(vhmmt::expert ALIAS vhmmt_expert)

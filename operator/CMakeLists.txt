# vhmmt::operator — the simulated sonographer (issue 10): perceives only the console (chain::Percept),
# acts only through the haptic device (chain::Action). Depends on expert/ and the chain's Operator
# port header; never on sim/ (no simulator truth; tests/operator/no_truth_test.sh checks it).
file(GLOB OPERATOR_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_operator ${OPERATOR_SRC})
target_include_directories(vhmmt_operator PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_operator PUBLIC vhmmt::expert vhmmt::comm nlohmann_json::nlohmann_json
                      yaml-cpp ${OpenCV_LIBS} Eigen3::Eigen)
add_library(vhmmt::operator ALIAS vhmmt_operator)

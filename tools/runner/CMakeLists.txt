# vhmmt::runner — scenario loading, the lockstep scheduler, result writing. Used by the CLI and
# by integration tests.
file(GLOB RUNNER_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_runner ${RUNNER_SRC})
target_include_directories(vhmmt_runner PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_runner PUBLIC vhmmt::sim vhmmt::expert vhmmt::controllers vhmmt::comm
                      nlohmann_json::nlohmann_json)
add_library(vhmmt::runner ALIAS vhmmt_runner)

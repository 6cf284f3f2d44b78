# vhmmt::chain — the teleoperation chain as parts: spec, scheduler, FollowerStation,
# ExpertStation, the Operator port, phases with a cache, sinks, one summary, real-time mode,
# tuning sweeps (on vhmmt::study's case runner; study depends on no chain code).
file(GLOB CHAIN_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_chain ${CHAIN_SRC})
target_link_libraries(vhmmt_chain PUBLIC vhmmt::study vhmmt::sim vhmmt::expert vhmmt::controllers vhmmt::comm
                      nlohmann_json::nlohmann_json yaml-cpp)
add_library(vhmmt::chain ALIAS vhmmt_chain)

# The vhmmt CLI: tools/vhmmt_main.cpp dispatches to one source file per subcommand (cmd_*.cpp).
file(GLOB TOOLS_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(vhmmt ${TOOLS_SRC})
target_include_directories(vhmmt PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt PRIVATE vhmmt::operator vhmmt::study vhmmt::regress vhmmt::video vhmmt::chain vhmmt::sim vhmmt::expert vhmmt::controllers vhmmt::comm
                      nlohmann_json::nlohmann_json)
target_compile_definitions(vhmmt PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

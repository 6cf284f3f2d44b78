# vhmmt::comm — LCM transport, delay/jitter/loss link, message validation, clocks, config reading.
file(GLOB COMM_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_comm ${COMM_SRC})
target_include_directories(vhmmt_comm PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(vhmmt_comm PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(vhmmt_comm PUBLIC vhmmt::lcmtypes PkgConfig::LCM yaml-cpp Eigen3::Eigen Threads::Threads)
add_library(vhmmt::comm ALIAS vhmmt_comm)

# vhmmt::video: videos of runs, replayed from their LCM logs without simulating (follower scene
# rendered with MuJoCo/OSMesa from logged joint angles, expert console composed with
# expert::ExpertConsole), overlays, layouts, H.264 through an ffmpeg pipe. `vhmmt video`.
add_library(vhmmt_video timeline.cpp scene_view.cpp encoder.cpp compose.cpp)
add_library(vhmmt::video ALIAS vhmmt_video)
target_include_directories(vhmmt_video PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_video PUBLIC vhmmt::sim vhmmt::expert vhmmt::controllers vhmmt::comm vhmmt::lcmtypes
                      ${OpenCV_LIBS})
target_compile_definitions(vhmmt_video PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# lcm-gen's decoders write doubles through int64_t pointers (lcm_coretypes.h,
# __double_decode_array): with strict aliasing, GCC 12 -O3 inlines them into a value-initialised
# message and reads the zeros back (observed: every ROBOT_STATE q decoded as 0).
target_compile_options(vhmmt_video PRIVATE -fno-strict-aliasing)

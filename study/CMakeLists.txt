# vhmmt::study — batch simulated user studies: the study file, case expansion with deterministic
# ids, the process scheduler (jobs, resume, shards, merge), statistics and the report. Runs
# each case as a `vhmmt run` subprocess, so it depends on no simulation code.
find_package(Boost 1.74 REQUIRED)  # header-only Boost.Math (libboost-math-dev)
file(GLOB STUDY_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vhmmt_study ${STUDY_SRC})
target_include_directories(vhmmt_study PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(vhmmt_study PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(vhmmt_study PUBLIC vhmmt::comm nlohmann_json::nlohmann_json yaml-cpp Boost::headers)
add_library(vhmmt::study ALIAS vhmmt_study)

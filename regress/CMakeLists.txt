# vhmmt::regress: the physics regression suite behind `vhmmt check` -- regression cases
# (scenarios/regression/<case>/), golden metrics with tolerances, and the built-in probes that
# measure physics with the libraries directly (stiffness curve, eccentricity against force, link).
add_library(vhmmt_regress probes.cpp golden.cpp overrides.cpp runner.cpp)
add_library(vhmmt::regress ALIAS vhmmt_regress)
target_include_directories(vhmmt_regress PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(vhmmt_regress PUBLIC vhmmt::chain vhmmt::sim vhmmt::controllers vhmmt::comm
                      nlohmann_json::nlohmann_json yaml-cpp ${OpenCV_LIBS})
target_compile_definitions(vhmmt_regress PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

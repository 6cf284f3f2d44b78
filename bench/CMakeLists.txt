# One Google Benchmark program per hot path: bench/bench_<name>.cpp -> build/bin/bench_<name>.
file(GLOB BENCH_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE vhmmt::study vhmmt::chain vhmmt::sim vhmmt::expert vhmmt::controllers vhmmt::comm
                        benchmark::benchmark)
  if(TARGET vhmmt::operator)
    target_link_libraries(${name} PRIVATE vhmmt::operator)
  endif()
  target_compile_definitions(${name} PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endforeach()

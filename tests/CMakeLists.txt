# One GoogleTest executable per test file: tests/<area>/<name>_test.cpp -> build/bin/test_<area>_<name>.
# Labels: the area, plus "slow" for files named *_slow_test.cpp. Tests run from the source root.
include(GoogleTest)
file(GLOB_RECURSE TEST_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${TEST_SRC})
  get_filename_component(name ${src} NAME_WE)
  get_filename_component(dir ${src} DIRECTORY)
  get_filename_component(area ${dir} NAME)
  set(target test_${area}_${name})
  string(REGEX REPLACE "_test$" "" target ${target})
  add_executable(${target} ${src})
  target_link_libraries(${target} PRIVATE vhmmt::study vhmmt::regress vhmmt::video vhmmt::chain vhmmt::sim vhmmt::expert vhmmt::controllers vhmmt::comm
                        GTest::gtest GTest::gtest_main GTest::gmock)
  if(TARGET vhmmt::operator)
    target_link_libraries(${target} PRIVATE vhmmt::operator)
  endif()
  target_compile_definitions(${target} PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                             VHMMT_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  set(labels ${area})
  if(name MATCHES "_slow_test$")
    list(APPEND labels slow)
  endif()
  # gtest_discover_tests flattens a label list ("LABELS expert slow" makes "slow" a property
  # name), so a slow test gets the one label <area>_slow (ctest -L/-LE take regular expressions:
  # -L expert and -L slow both match it, -LE slow excludes it)
  string(REPLACE ";" "_" labels_arg "${labels}")
  gtest_discover_tests(${target} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                       PROPERTIES LABELS "${labels_arg}" DISCOVERY_TIMEOUT 60)
endforeach()
# shell-level tests (CLI, external tools) live in tests/*/*.sh and are added by their area
file(GLOB_RECURSE TEST_SH CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.sh)
foreach(sh ${TEST_SH})
  get_filename_component(name ${sh} NAME_WE)
  get_filename_component(dir ${sh} DIRECTORY)
  get_filename_component(area ${dir} NAME)
  add_test(NAME sh_${area}_${name} COMMAND bash ${sh} ${CMAKE_BINARY_DIR}/bin
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set(labels ${area} cli)
  if(name MATCHES "_slow_test$")
    list(APPEND labels slow)
  endif()
  set_tests_properties(sh_${area}_${name} PROPERTIES LABELS "${labels}" TIMEOUT 600 SKIP_RETURN_CODE 77)
endforeach()
# The same B-mode frames rendered by the library (per-ISA clones) and by sim/ultrasound.cpp built
# without clones (tests/sensors/ultrasound_isa_test.sh compares them). The copy takes the
# library's compile options for that file (sim/CMakeLists.txt): source file properties are per
# directory.
add_executable(us_image_hashes ${CMAKE_CURRENT_SOURCE_DIR}/sensors/us_image_hashes.cpp)
add_executable(us_image_hashes_baseline ${CMAKE_CURRENT_SOURCE_DIR}/sensors/us_image_hashes.cpp
               ${CMAKE_SOURCE_DIR}/sim/ultrasound.cpp)
get_source_file_property(us_opts ${CMAKE_SOURCE_DIR}/sim/ultrasound.cpp DIRECTORY ${CMAKE_SOURCE_DIR}/sim COMPILE_OPTIONS)
if(us_opts)
  set_source_files_properties(${CMAKE_SOURCE_DIR}/sim/ultrasound.cpp PROPERTIES COMPILE_OPTIONS "${us_opts}")
endif()
foreach(t us_image_hashes us_image_hashes_baseline)
  target_link_libraries(${t} PRIVATE vhmmt::sim)
  target_compile_definitions(${t} PRIVATE VHMMT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endforeach()
target_compile_definitions(us_image_hashes_baseline PRIVATE VHMMT_NO_TARGET_CLONES)

# One test binary per library; ctest runs their cases in parallel (ctest -j).
function(cow_add_test_binary name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "COW_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data")
endfunction()

add_subdirectory(engine)
add_subdirectory(scenes)
add_subdirectory(systems)
add_subdirectory(tools)

# One test binary per library; ctest runs their cases in parallel (ctest -j).
function(cow_add_test_binary name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock)
  # A model cache in the build tree shared by the tests that load real models (never the user's).
  target_compile_definitions(${name} PRIVATE
                             COW_TEST_MODEL_CACHE="${CMAKE_BINARY_DIR}/test-model-cache")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(engine)
add_subdirectory(json)
add_subdirectory(image)
add_subdirectory(nn)
add_subdirectory(scenes)
add_subdirectory(slam)
add_subdirectory(systems)
add_subdirectory(run)
add_subdirectory(io)
if(COW_MPI)
  add_subdirectory(dist)
endif()
add_subdirectory(tools)
add_subdirectory(video)

# End-to-end tests of the `cow` command: run the built binary, check output and exit codes.
cow_add_test_binary(cow_tools_tests
  cli_test.cpp
  drift_test.cpp
  eval_test.cpp
  glb_test.cpp
  import_test.cpp
  profile_test.cpp
  report_test.cpp
  render_map_test.cpp
  reference_test.cpp
)
target_include_directories(cow_tools_tests PRIVATE ${CMAKE_SOURCE_DIR})
# The shared-cache test reads back what the runs left in the cache (models, houses, episodes).
target_link_libraries(cow_tools_tests PRIVATE cow_run cow_scenes opencv_core opencv_imgcodecs ZLIB::ZLIB)
target_compile_definitions(cow_tools_tests PRIVATE COW_BINARY="$<TARGET_FILE:cow>"
                           COW_REFERENCE_DIR="${CMAKE_SOURCE_DIR}/tests/data/reference"
                           COW_CLIP_FIXTURES="${CMAKE_SOURCE_DIR}/tests/data/clip")
add_dependencies(cow_tools_tests cow)
# Files tests leave for people to look at (report_test.cpp's browser screenshot).
target_compile_definitions(cow_tools_tests PRIVATE
                           COW_TEST_ARTIFACTS="${CMAKE_BINARY_DIR}/test-artifacts")
target_link_libraries(cow_tools_tests PRIVATE nlohmann_json::nlohmann_json)
# import_test.cpp writes .sh3d files as Sweet Home 3D does (zips), glb_test.cpp scans as HM3D
# ships them (GLB files).
target_link_libraries(cow_tools_tests PRIVATE PkgConfig::LIBZIP TinyGLTF::TinyGLTF)

# Episode videos (cow eval --video).
target_sources(cow_tools_tests PRIVATE
  video_test.cpp
)
target_link_libraries(cow_tools_tests PRIVATE opencv_videoio)

# cow eval under mpirun (rank 0 coordinating), when cow is built with MPI.
if(COW_MPI)
  target_sources(cow_tools_tests PRIVATE mpi_eval_test.cpp)
  target_compile_definitions(cow_tools_tests PRIVATE COW_MPIRUN="${MPIEXEC_EXECUTABLE}")
endif()

cow_add_test_binary(cow_image_tests image_test.cpp)
target_link_libraries(cow_image_tests PRIVATE cow_image opencv_core opencv_imgcodecs)
target_compile_definitions(cow_image_tests PRIVATE
                           COW_FUZZ_CORPUS_DIR="${CMAKE_SOURCE_DIR}/fuzz/corpus")

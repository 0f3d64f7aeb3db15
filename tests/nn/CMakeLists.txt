cow_add_test_binary(nn_tests
  safetensors_test.cpp
  clip_weights_test.cpp
  clip_model_test.cpp
  tokenizer_test.cpp
  image_preprocess_test.cpp
  prompts_test.cpp
)
target_link_libraries(nn_tests PRIVATE cow_nn)
target_include_directories(nn_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(nn_tests PRIVATE COW_CLIP_FIXTURES="${CMAKE_SOURCE_DIR}/tests/data/clip")

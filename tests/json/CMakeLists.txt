cow_add_test_binary(cow_json_tests
  json_test.cpp
)
target_link_libraries(cow_json_tests PRIVATE cow_json)

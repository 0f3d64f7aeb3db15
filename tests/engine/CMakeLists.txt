cow_add_test_binary(cow_engine_tests
  table_test.cpp
)
target_link_libraries(cow_engine_tests PRIVATE cow_engine)

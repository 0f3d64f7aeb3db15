cow_add_test_binary(cow_engine_tests
  config_test.cpp
  episode_stream_test.cpp
  log_test.cpp
  pipeline_test.cpp
  rng_test.cpp
  table_test.cpp
  threads_test.cpp
  trace_test.cpp
)
target_link_libraries(cow_engine_tests PRIVATE cow_engine)

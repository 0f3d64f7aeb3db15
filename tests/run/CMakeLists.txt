cow_add_test_binary(cow_run_tests
  world_test.cpp
  evaluator_test.cpp
  config_truth_test.cpp
  profile_test.cpp
)
target_link_libraries(cow_run_tests PRIVATE cow_run cow_io)

cow_add_test_binary(cow_dist_tests
  hand_out_test.cpp
)
target_link_libraries(cow_dist_tests PRIVATE cow_dist)

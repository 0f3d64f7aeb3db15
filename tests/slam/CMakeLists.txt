cow_add_test_binary(cow_slam_tests
  pose_graph_test.cpp
  scan_matcher_test.cpp
)
target_link_libraries(cow_slam_tests PRIVATE cow_slam)

cow_add_test_binary(cow_io_tests
  episodes_test.cpp
  profile_report_test.cpp
  summary_test.cpp
  trajectory_test.cpp
  video_test.cpp
)
target_link_libraries(cow_io_tests PRIVATE cow_io opencv_videoio)

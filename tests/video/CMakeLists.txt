cow_add_test_binary(cow_video_tests
  mp4_writer_test.cpp
)
target_link_libraries(cow_video_tests PRIVATE cow_video cow_scenes opencv_videoio opencv_imgproc)

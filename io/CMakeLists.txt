# What a run writes: episode videos.
add_library(cow_io
  video.cpp
)
target_include_directories(cow_io PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_io PUBLIC cow_run cow_video PRIVATE opencv_imgcodecs opencv_imgproc
                      opencv_core TBB::tbb)

# Video files: MPEG-4 in MP4 through FFmpeg's libraries.
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil)

add_library(cow_video
  mp4_writer.cpp
)
target_include_directories(cow_video PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_video PUBLIC cow_engine opencv_core PRIVATE opencv_imgproc PkgConfig::FFMPEG)

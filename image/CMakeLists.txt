# Images from files and bytes (PNG, JPEG... through OpenCV's codecs), as RGB8.
add_library(cow_image image.cpp)
target_include_directories(cow_image PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_image PUBLIC cow_engine PRIVATE opencv_core opencv_imgcodecs opencv_imgproc)

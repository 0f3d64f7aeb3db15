# Plain structs, one header per concern, no behaviour.
add_library(cow_components INTERFACE)
target_include_directories(cow_components INTERFACE ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_components INTERFACE cow_engine)

# Systems: free functions over the agent table, one per file pair.
add_library(cow_systems)
target_include_directories(cow_systems PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_systems PUBLIC cow_scenes cow_engine PRIVATE embree TBB::tbb)

# Rendering.
target_sources(cow_systems PRIVATE
  render.cpp
)
# Lets sqrt in the 16-lane shading loop vectorise (it never sees a negative argument).
set_source_files_properties(render.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)

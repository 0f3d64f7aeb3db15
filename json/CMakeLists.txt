# Reading and writing the project's JSON files: one parser (exact floats, repeated keys refused),
# one field reader that names the field's path in every error, and the pretty-printer.
add_library(cow_json json.cpp)
target_include_directories(cow_json PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_json PUBLIC nlohmann_json::nlohmann_json)

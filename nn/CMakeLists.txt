# Neural networks: safetensors, the GEMM backend (oneDNN), CLIP's encoders, tokenizer,
# preprocessing and prompt ensembles.
find_package(dnnl REQUIRED)
find_package(OpenMP REQUIRED)
pkg_check_modules(PCRE2 REQUIRED IMPORTED_TARGET libpcre2-8)

add_library(cow_nn
  safetensors.cpp
  clip_weights.cpp
  gemm.cpp
  clip_model.cpp
  tokenizer.cpp
  image_preprocess.cpp
  prompts.cpp
)
target_include_directories(cow_nn PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_nn PUBLIC cow_engine PRIVATE DNNL::dnnl OpenMP::OpenMP_CXX
                      PkgConfig::PCRE2 ZLIB::ZLIB TBB::tbb nlohmann_json::nlohmann_json)

// The CLIP image features of every active slot's frame: the frozen backbone's embedding a
// learned explorer takes as its observation (the seed paper's Hab.-Learn / Robo.-Learn), from the
// engine's batched ViT. Frames go through the encoder in fixed chunks, so a slot's features do
// not depend on the batch it is in.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/table.hpp"
#include "nn/clip_model.hpp"

namespace cow {

// [embed_dim] float32 per slot: ClipModel::encodeImages of the slot's RGB frame (CLIP's resize,
// centre crop and normalization), L2-normalized.
inline constexpr ColumnKey<float> kClipFeatures{"clip_features"};

class ClipFeatureSystem {
 public:
  // The model must outlive the system.
  explicit ClipFeatureSystem(nn::ClipModel& model) : model_(model) {}
  void addColumns(Table& table) const;
  // kClipFeatures of every slot `drawn` marks (1: its kRgb is a new frame), from kRgb
  // ([height, width, 3]). Returns the frames encoded.
  int64_t run(int32_t width, int32_t height, std::span<const int32_t> drawn, Table& table);

 private:
  nn::ClipModel& model_;
  std::vector<float> pixels_, features_;  // scratch, grown once to a chunk
  std::vector<int32_t> slots_;
};

}  // namespace cow

// Walking a straight segment through a grid of unit cells, shared by the systems that trace the
// agent's top-down grids (mapping's free-space rays, the reward system's count of cells entered).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

namespace cow {

// floor() as an integer, without the libm call that baseline x86-64 (no SSE4.1 round) makes of
// std::floor. Clamped first, NaN included, so that the conversion is always defined; anything
// that far out is off any grid either way.
inline int32_t floorToInt(float v) {
  v = v > -1e8f ? (v < 1e8f ? v : 1e8f) : -1e8f;
  const int32_t i = static_cast<int32_t>(v);
  return i - (v < static_cast<float>(i) ? 1 : 0);
}

// Calls visit(col, row) for every cell the segment (u0, v0) -> (u1, v1) crosses, in order, both
// ends included; coordinates in cells (u = column, v = row), cells unbounded (the caller checks
// its grid). Amanatides-Woo traversal; when float rounding disagrees with the end cell, the walk
// is steered so that it always stops exactly there.
template <class Visit>
inline void walkSegmentCells(float u0, float v0, float u1, float v1, Visit&& visit) {
  int32_t col = floorToInt(u0), row = floorToInt(v0);
  const int32_t col1 = floorToInt(u1), row1 = floorToInt(v1);
  const float du = u1 - u0, dv = v1 - v0;
  const float inf = std::numeric_limits<float>::infinity();
  const int32_t step_col = du > 0 ? 1 : -1, step_row = dv > 0 ? 1 : -1;
  const float delta_col = du != 0 ? std::abs(1.0f / du) : inf;
  const float delta_row = dv != 0 ? std::abs(1.0f / dv) : inf;
  float next_col = du > 0   ? (static_cast<float>(col + 1) - u0) / du
                   : du < 0 ? (u0 - static_cast<float>(col)) / -du
                            : inf;
  float next_row = dv > 0   ? (static_cast<float>(row + 1) - v0) / dv
                   : dv < 0 ? (v0 - static_cast<float>(row)) / -dv
                            : inf;
  const int32_t steps = std::abs(col1 - col) + std::abs(row1 - row);
  for (int32_t k = 0;; ++k) {
    visit(col, row);
    if (k == steps) break;
    const bool along_col = row == row1 || (col != col1 && next_col < next_row);
    if (along_col) {
      col += step_col;
      next_col += delta_col;
    } else {
      row += step_row;
      next_row += delta_row;
    }
  }
}

}  // namespace cow

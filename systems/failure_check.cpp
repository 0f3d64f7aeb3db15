#include "systems/failure_check.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "engine/trace.hpp"
#include "systems/act.hpp"
#include "systems/sensor_noise.hpp"

namespace cow {

DepthChange depthChange(const float* now, const float* before, size_t n) {
  // Two plain accumulators and an integer count: the loop is bound by the adds' latency.
  double sum = 0, sum_sq = 0;
  int64_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!(now[i] > 0.0f) || !(before[i] > 0.0f)) continue;
    const double diff = std::abs(static_cast<double>(now[i]) - before[i]);
    sum += diff;
    sum_sq += diff * diff;
    ++count;
  }
  return {sum, static_cast<double>(count), sum_sq};
}

void addFailureCheckColumns(Table& table, PreviousFrame previous) {
  COW_ASSERT(table.has(kDepth.name));
  const std::vector<int64_t> depth_shape = table.info(kDepth.name).slot_shape;
  if (previous == PreviousFrame::kMeasuredByRender && !table.has(kDepthChange.name))
    table.add(kDepthChange, {(depth_shape[0] + kDepthChangeRows - 1) / kDepthChangeRows});
  if (previous == PreviousFrame::kCopied && !table.has(kPreviousDepth.name))
    table.add(kPreviousDepth, depth_shape);
  if (previous == PreviousFrame::kDisparity && !table.has(kPreviousDisparity.name))
    table.add(kPreviousDisparity, depth_shape);
  if (!table.has(kPreviousDepthValid.name)) table.add(kPreviousDepthValid);
  if (!table.has(kActionFailed.name)) table.add(kActionFailed);
  addExecutedActionColumn(table);
}

void resetFailureCheck(Table& table, int32_t slot) {
  table.slot(kPreviousDepthValid, slot)[0] = 0;
  table.slot(kActionFailed, slot)[0] = 0;
  table.slot(kExecutedAction, slot)[0] = kNoAction;
}

bool judgesDepthChange(const Table& table, int32_t slot) {
  return table.get(kPreviousDepthValid)[slot] != 0 &&
         table.get(kExecutedAction)[slot] == static_cast<int32_t>(Action::kMoveForward);
}

void failureCheckSystem(const Config& config, Table& table) {
  const std::span<const int32_t> active =
      table.has(kActive.name) ? table.get(kActive) : std::span<const int32_t>{};
  const std::span<const float> depth = table.get(kDepth);
  const bool copied = table.has(kPreviousDepth.name);
  const bool disparity = table.has(kPreviousDisparity.name);
  const std::span<float> previous = copied ? table.get(kPreviousDepth) : std::span<float>{};
  const std::span<uint16_t> previous_units =
      disparity ? table.get(kPreviousDisparity) : std::span<uint16_t>{};
  const std::span<DepthChange> measured =
      copied || disparity ? std::span<DepthChange>{} : table.get(kDepthChange);
  const std::span<int32_t> valid = table.get(kPreviousDepthValid);
  const std::span<int32_t> failed = table.get(kActionFailed);
  const std::vector<int64_t>& shape = table.info(kDepth.name).slot_shape;
  const auto width = static_cast<size_t>(shape[1]);
  const auto pixels = static_cast<size_t>(shape[0]) * width;
  const auto blocks = static_cast<size_t>((shape[0] + kDepthChangeRows - 1) / kDepthChangeRows);
  const double threshold = config.failure_threshold_m;

  // A slot is one pass over two images (50k pixels at 224x224): one slot per task is plenty.
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, table.capacity()),
      traced([&](const tbb::blocked_range<int32_t>& r) {
        thread_local std::vector<float> block_before;  // a block of the frame kept in 16 bits
        for (int32_t s = r.begin(); s != r.end(); ++s) {
          if (!active.empty() && active[s] == 0) continue;
          const size_t slot = static_cast<size_t>(s);
          const float* d = depth.data() + pixels * slot;
          float* p = copied ? previous.data() + pixels * slot : nullptr;
          uint16_t* units = disparity ? previous_units.data() + pixels * slot : nullptr;
          int32_t judged_failed = 0;
          if (judgesDepthChange(table, s)) {
            // The blocks' sums in order: the same bits on any thread, whichever way the
            // previous frame was kept or measured.
            DepthChange total;
            for (size_t b = 0; b < blocks; ++b) {
              const size_t first = b * kDepthChangeRows * width;
              const size_t n = std::min(pixels - first, kDepthChangeRows * width);
              DepthChange block;
              if (copied) {
                block = depthChange(d + first, p + first, n);
              } else if (disparity) {
                block_before.resize(n);
                readingsOfDisparityUnits(units + first, block_before.data(), n);
                block = depthChange(d + first, block_before.data(), n);
              } else {
                block = measured[slot * blocks + b];
              }
              total.sum += block.sum;
              total.sum_sq += block.sum_sq;
              total.count += block.count;
            }
            if (total.count > 0) {
              const double mean = total.sum / total.count;
              const double variance = std::max(0.0, total.sum_sq / total.count - mean * mean);
              judged_failed = mean < threshold && std::sqrt(variance) < threshold;
            }
          }
          failed[s] = judged_failed;
          if (copied) std::memcpy(p, d, pixels * sizeof(float));
          if (disparity) {
            const bool held = disparityUnitsOfReadings(d, units, pixels);
            COW_ASSERT(held);  // only frames the depth noise gave are kept so
          }
          valid[s] = 1;
        }
      }));
}

}  // namespace cow

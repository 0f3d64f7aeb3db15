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

void addFailureCheckColumns(Table& table, bool measured_by_render) {
  COW_ASSERT(table.has(kDepth.name));
  const std::vector<int64_t> depth_shape = table.info(kDepth.name).slot_shape;
  if (measured_by_render) {
    if (!table.has(kDepthChange.name))
      table.add(kDepthChange, {(depth_shape[0] + kDepthChangeRows - 1) / kDepthChangeRows});
  } else if (!table.has(kPreviousDepth.name)) {
    table.add(kPreviousDepth, depth_shape);
  }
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
  const bool kept = table.has(kPreviousDepth.name);
  const std::span<float> previous = kept ? table.get(kPreviousDepth) : std::span<float>{};
  const std::span<DepthChange> measured = kept ? std::span<DepthChange>{} : table.get(kDepthChange);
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
        for (int32_t s = r.begin(); s != r.end(); ++s) {
          if (!active.empty() && active[s] == 0) continue;
          const float* d = depth.data() + pixels * static_cast<size_t>(s);
          float* p = kept ? previous.data() + pixels * static_cast<size_t>(s) : nullptr;
          int32_t judged_failed = 0;
          if (judgesDepthChange(table, s)) {
            // The blocks' sums in order: the same bits on any thread, whether render measured
            // them or they are measured here.
            DepthChange total;
            for (size_t b = 0; b < blocks; ++b) {
              const size_t first = b * kDepthChangeRows * width;
              const DepthChange block =
                  kept ? depthChange(d + first, p + first,
                                     std::min(pixels - first, kDepthChangeRows * width))
                       : measured[static_cast<size_t>(s) * blocks + b];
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
          if (kept) std::memcpy(p, d, pixels * sizeof(float));
          valid[s] = 1;
        }
      }));
}

}  // namespace cow

#include "systems/failure_check.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "engine/trace.hpp"
#include "systems/act.hpp"

namespace cow {

void addFailureCheckColumns(Table& table) {
  COW_ASSERT(table.has(kDepth.name));
  if (!table.has(kPreviousDepth.name))
    table.add(kPreviousDepth, table.info(kDepth.name).slot_shape);
  if (!table.has(kPreviousDepthValid.name)) table.add(kPreviousDepthValid);
  if (!table.has(kActionFailed.name)) table.add(kActionFailed);
  addExecutedActionColumn(table);
}

void resetFailureCheck(Table& table, int32_t slot) {
  table.slot(kPreviousDepthValid, slot)[0] = 0;
  table.slot(kActionFailed, slot)[0] = 0;
  table.slot(kExecutedAction, slot)[0] = kNoAction;
}

void failureCheckSystem(const Config& config, Table& table) {
  const std::span<const int32_t> active =
      table.has(kActive.name) ? table.get(kActive) : std::span<const int32_t>{};
  const std::span<const float> depth = table.get(kDepth);
  const std::span<float> previous = table.get(kPreviousDepth);
  const std::span<int32_t> valid = table.get(kPreviousDepthValid);
  const std::span<const int32_t> executed = table.get(kExecutedAction);
  const std::span<int32_t> failed = table.get(kActionFailed);
  const auto pixels = static_cast<size_t>(table.info(kDepth.name).elements_per_slot);
  COW_ASSERT(static_cast<size_t>(table.info(kPreviousDepth.name).elements_per_slot) == pixels);
  const double threshold = config.failure_threshold_m;

  // A slot is one pass over two images (50k pixels at 224x224): one slot per task is plenty.
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, table.capacity()),
      traced([&](const tbb::blocked_range<int32_t>& r) {
        for (int32_t s = r.begin(); s != r.end(); ++s) {
          if (!active.empty() && active[s] == 0) continue;
          const float* d = depth.data() + pixels * static_cast<size_t>(s);
          float* p = previous.data() + pixels * static_cast<size_t>(s);
          int32_t judged_failed = 0;
          if (valid[s] != 0 && executed[s] == static_cast<int32_t>(Action::kMoveForward)) {
            // Sum and sum of squares in double, in pixel order: exact enough for differences
            // of metres over a few hundred thousand pixels, and the same bits on any thread.
            // (Interleaved accumulators or a fused copy measured slower: the pass is bound by
            // memory, about 7 GB/s on a 2-core machine.)
            double sum = 0, sum_sq = 0;
            int64_t n = 0;
            for (size_t i = 0; i < pixels; ++i) {
              if (!(d[i] > 0.0f) || !(p[i] > 0.0f)) continue;
              const double diff = std::abs(static_cast<double>(d[i]) - p[i]);
              sum += diff;
              sum_sq += diff * diff;
              ++n;
            }
            if (n > 0) {
              const double mean = sum / static_cast<double>(n);
              const double variance = std::max(0.0, sum_sq / static_cast<double>(n) - mean * mean);
              judged_failed = mean < threshold && std::sqrt(variance) < threshold;
            }
          }
          failed[s] = judged_failed;
          std::memcpy(p, d, pixels * sizeof(float));
          valid[s] = 1;
        }
      }));
}

}  // namespace cow

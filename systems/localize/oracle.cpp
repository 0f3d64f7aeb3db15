#include "systems/localize/oracle.hpp"

#include <tbb/parallel_for.h>

#include <cstdint>
#include <vector>

#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/observation.hpp"
#include "components/saliency.hpp"
#include "engine/trace.hpp"

namespace cow {

void addLocalizerColumns(int32_t width, int32_t height, Table& table) {
  table.add(kSaliency, {height, width});
  table.add(kLocalizerFired);
}

void OracleLocalizer::localize(const LocalizeInputs& inputs, Table& table) {
  const std::span<const int32_t> active = table.get(kActive);
  const std::span<const int32_t> scene_index = table.get(kSceneIndex);
  const std::span<const int32_t> goal_index = table.get(kGoalIndex);
  const std::span<int32_t> fired = table.get(kLocalizerFired);
  const int64_t pixels = table.info(kInstance.name).elements_per_slot;
  COW_ASSERT(table.info(kSaliency.name).elements_per_slot == pixels);
  tbb::parallel_for(0, table.capacity(), traced([&](int32_t slot) {
                      if (active[slot] == 0) return;
                      const Scene& scene = *inputs.scenes[static_cast<size_t>(scene_index[slot])];
                      const std::string& goal = inputs.goals[static_cast<size_t>(goal_index[slot])];
                      std::vector<uint8_t>& is_goal = is_goal_scratch_.local();
                      is_goal.assign(scene.instances.size() + 1, 0);
                      for (const Instance& inst : scene.instances)
                        is_goal[static_cast<size_t>(inst.id)] = inst.category == goal;
                      const std::span<const InstanceId> instance = table.slot(kInstance, slot);
                      const std::span<float> saliency = table.slot(kSaliency, slot);
                      int64_t on_goal = 0;
                      for (int64_t i = 0; i < pixels; ++i) {
                        const uint8_t hit =
                            is_goal[static_cast<size_t>(instance[static_cast<size_t>(i)])];
                        saliency[static_cast<size_t>(i)] = static_cast<float>(hit);
                        on_goal += hit;
                      }
                      fired[slot] = on_goal > 0 && static_cast<float>(on_goal) >=
                                                       min_fraction_ * static_cast<float>(pixels);
                    }));
}

}  // namespace cow

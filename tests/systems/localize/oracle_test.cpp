// The oracle localizer: saliency exactly on the goal category's pixels, firing above the area
// floor, per slot in a batch.
#include "systems/localize/oracle.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/observation.hpp"
#include "components/saliency.hpp"

namespace cow {
namespace {

Scene threeInstances() {
  Scene scene;
  scene.name = "oracle-test";
  for (const char* category : {"wall", "chair", "plant"}) {
    Instance inst;
    inst.id = static_cast<int32_t>(scene.instances.size()) + 1;
    inst.category = category;
    scene.instances.push_back(inst);
  }
  return scene;
}

TEST(OracleLocalizer, SaliencyOnGoalPixelsAndFiresAboveTheFloor) {
  constexpr int32_t kW = 40, kH = 25;  // 1000 pixels
  Table table(3);
  table.add(kActive);
  table.add(kSceneIndex);
  table.add(kGoalIndex);
  table.add(kInstance, {kH, kW});
  addLocalizerColumns(kW, kH, table);
  const Scene scene = threeInstances();
  const Scene* scenes[] = {&scene};
  const std::vector<std::string> goals = {"chair", "plant", "sofa"};
  for (int32_t s = 0; s < 3; ++s) {
    table.get(kActive)[s] = 1;
    table.get(kGoalIndex)[s] = s;
    auto ids = table.slot(kInstance, s);
    for (int32_t i = 0; i < kW * kH; ++i) ids[i] = i < 10 ? 2 : (i < 11 ? 3 : (i < 500 ? 1 : 0));
  }
  OracleLocalizer oracle(0.005f);  // 5 pixels of 1000
  oracle.localize({scenes, goals}, table);

  // Slot 0 looks for a chair: instance 2 on pixels 0..9 -> 1.0 there, 0 elsewhere, fired.
  auto s0 = table.slot(kSaliency, 0);
  for (int32_t i = 0; i < kW * kH; ++i) EXPECT_EQ(s0[i], i < 10 ? 1.0f : 0.0f) << i;
  EXPECT_EQ(table.get(kLocalizerFired)[0], 1);
  // Slot 1 looks for a plant: one pixel, below the 5-pixel floor: saliency there, not fired.
  auto s1 = table.slot(kSaliency, 1);
  EXPECT_EQ(s1[10], 1.0f);
  EXPECT_EQ(s1[0], 0.0f);
  EXPECT_EQ(table.get(kLocalizerFired)[1], 0);
  // Slot 2 looks for a sofa, which the scene does not have.
  auto s2 = table.slot(kSaliency, 2);
  for (int32_t i = 0; i < kW * kH; ++i) EXPECT_EQ(s2[i], 0.0f);
  EXPECT_EQ(table.get(kLocalizerFired)[2], 0);
}

TEST(OracleLocalizer, InactiveSlotsAreLeftAlone) {
  Table table(2);
  table.add(kActive);
  table.add(kSceneIndex);
  table.add(kGoalIndex);
  table.add(kInstance, {2, 2});
  addLocalizerColumns(2, 2, table);
  const Scene scene = threeInstances();
  const Scene* scenes[] = {&scene};
  const std::vector<std::string> goals = {"chair"};
  table.get(kActive)[0] = 1;
  for (int32_t s = 0; s < 2; ++s)
    for (auto& id : table.slot(kInstance, s)) id = 2;
  table.slot(kSaliency, 1)[0] = 0.5f;
  table.get(kLocalizerFired)[1] = 7;
  OracleLocalizer().localize({scenes, goals}, table);
  EXPECT_EQ(table.slot(kSaliency, 0)[3], 1.0f);
  EXPECT_EQ(table.get(kLocalizerFired)[0], 1);
  EXPECT_EQ(table.slot(kSaliency, 1)[0], 0.5f);
  EXPECT_EQ(table.get(kLocalizerFired)[1], 7);
}

}  // namespace
}  // namespace cow

// A generated robothor-like apartment with ObjectNav episodes sampled in it, for the run layer's
// tests (built once per test binary: loading it takes a second).
#pragma once

#include <map>
#include <memory>

#include "run/houses.hpp"
#include "scenes/categories.hpp"
#include "scenes/episodes.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/scene_builder.hpp"
#include "tests/support/test_support.hpp"

namespace cow::testing {

struct Apartment {
  Scene scene;
  SampledEpisodes sampled;
  // The sampled episodes as a dataset (ids are positions, as datasetEpisodes gives them).
  ObjectNavDataset dataset() const {
    ObjectNavDataset d;
    d.episodes = sampled.episodes;
    d.goals_by_category = sampled.goals_by_category;
    return d;
  }
};

// robothor-like val house 2 with `episodes` episodes sampled with seed 3.
inline const Apartment& apartment(int32_t episodes) {
  static std::map<int32_t, std::unique_ptr<Apartment>> made;
  std::unique_ptr<Apartment>& a = made[episodes];
  if (!a) {
    const Catalog catalog = testCatalog();
    a = std::make_unique<Apartment>();
    a->scene = buildScene(generateHouse(catalog, CategoryTable::load(), "robothor-like", "val", 2),
                          catalog);
    const std::unique_ptr<LoadedHouse> house = prepareHouse("apartment", a->scene, {});
    const VisibilityFn visible = visibilityByRays([&](Vec3f o, Vec3f d, float t_max) {
      return firstHitInstance(*house->render, o, d, t_max);
    });
    a->sampled = sampleEpisodes(a->scene, *house->navmesh, "apartment",
                                presetCategories("robothor-like"), visible, episodes, 3);
  }
  return *a;
}

}  // namespace cow::testing

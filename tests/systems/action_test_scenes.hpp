// Small hand-built scenes for the action systems' tests (act, failure_check, odometry, reward):
// floor rectangles and wall boxes as one triangle soup, with one grey material so they also render.
#pragma once

#include <cstdint>
#include <string>

#include "scenes/navmesh.hpp"
#include "scenes/scene.hpp"
#include "tests/support/synthetic_scene.hpp"

namespace cow::testing {

using ActionSceneBuilder = SyntheticSceneBuilder;

// A 6 m x 4 m floor (x in [0, 6], z in [0, 4]) closed by walls outside it; with `divider`, a
// wall across x in [2.95, 3.05] for the whole depth cuts it in two.
inline Scene walledFloor(bool divider) {
  ActionSceneBuilder b;
  b.floor(0, 0, 6, 4);
  b.wall(-0.1f, -0.1f, 6.1f, 0);
  b.wall(-0.1f, 4, 6.1f, 4.1f);
  b.wall(-0.1f, 0, 0, 4);
  b.wall(6, 0, 6.1f, 4);
  if (divider) b.wall(2.95f, 0, 3.05f, 4);
  return b.build("action-test");
}

// The navmeshes of walledFloor without and with the divider, built once for the whole binary
// (a build takes tens of milliseconds).
inline const NavMesh& openMesh() {
  static const NavMesh mesh = NavMesh::build(walledFloor(false));
  return mesh;
}
inline const NavMesh& dividedMesh() {
  static const NavMesh mesh = NavMesh::build(walledFloor(true));
  return mesh;
}

}  // namespace cow::testing

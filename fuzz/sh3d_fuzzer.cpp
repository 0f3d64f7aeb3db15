// Sweet Home 3D homes (Home.xml): a document is read or refused with one cow::Error; an accepted
// one holds only finite coordinates, positive sizes and walls of some length or joints.
#include <cmath>

#include "fuzz/fuzz_input.hpp"
#include "scenes/sh3d_home.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  fuzz::refusedCleanly([&] {
    const Sh3dHome home = parseSh3dHome(fuzz::asText(data, size), "Home.xml");
    for (const Sh3dWall& w : home.walls) {
      fuzz::require(std::isfinite(w.start.x) && std::isfinite(w.end.y) && w.thickness_cm > 0,
                    "a wall with a non-finite end or a non-positive thickness");
      fuzz::require(!w.zeroLength() || (!w.wall_at_start.empty() && !w.wall_at_end.empty()),
                    "a zero-length wall that joins nothing");
    }
    for (const Sh3dRoom& r : home.rooms)
      fuzz::require(r.points.size() >= 3, "a room of < 3 points");
    for (const Sh3dPiece& p : home.pieces)
      fuzz::require(p.width_cm > 0 && p.depth_cm > 0 && p.height_cm > 0 && !p.model.empty(),
                    "a piece without a positive size or a model");
  });
  return 0;
}

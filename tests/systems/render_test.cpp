#include "systems/render.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "engine/error.hpp"
#include "systems/failure_check.hpp"

namespace cow {
namespace {

// A box room, x in [-2, 2], z in [-3, 3], y in [0, 2.5], every surface a quad of its own
// instance. The far wall (z = -3) carries a checker texture of 8x8-texel squares on a 64x64
// texture, u = (x + 2) / 4, v = y / 2.5.
inline constexpr float kHalfX = 2.0f, kHalfZ = 3.0f, kTop = 2.5f;
enum : int32_t { kFloor = 1, kCeiling, kFarWall, kNearWall, kLeftWall, kRightWall, kPane };
inline constexpr int kCheckerSize = 64, kCheckerSquare = 8;
inline constexpr uint8_t kBright = 240, kDark = 40;

void addQuad(Scene& scene, Vec3f a, Vec3f b, Vec3f c, Vec3f d, Vec2f ua, Vec2f ub, Vec2f uc,
             Vec2f ud, int32_t material, int32_t instance) {
  const uint32_t first = static_cast<uint32_t>(scene.mesh.positions.size());
  scene.mesh.positions.insert(scene.mesh.positions.end(), {a, b, c, d});
  scene.mesh.uvs.insert(scene.mesh.uvs.end(), {ua, ub, uc, ud});
  scene.mesh.triangles.push_back({first, first + 1, first + 2});
  scene.mesh.triangles.push_back({first, first + 2, first + 3});
  for (int k = 0; k < 2; ++k) {
    scene.mesh.triangle_material.push_back(material);
    scene.mesh.triangle_instance.push_back(instance);
  }
}

Texture checker() {
  Texture t;
  t.name = "checker";
  t.width = t.height = kCheckerSize;
  t.rgb.resize(kCheckerSize * kCheckerSize * 3);
  for (int y = 0; y < kCheckerSize; ++y)
    for (int x = 0; x < kCheckerSize; ++x)
      for (int c = 0; c < 3; ++c)
        t.rgb[(y * kCheckerSize + x) * 3 + c] =
            ((x / kCheckerSquare + y / kCheckerSquare) & 1) ? kBright : kDark;
  return t;
}

// pane_opacity < 0: no pane; else a quad across the room at z = -1 with that opacity.
Scene boxRoom(float pane_opacity = -1.0f) {
  Scene scene;
  scene.name = "box-room";
  scene.textures.push_back(checker());
  scene.materials.push_back(Material{"grey", {0.6f, 0.6f, 0.6f}, -1, 1.0f});
  scene.materials.push_back(Material{"checker", {1.0f, 1.0f, 1.0f}, 0, 1.0f});
  scene.materials.push_back(Material{"red", {0.8f, 0.1f, 0.1f}, -1, 1.0f});
  scene.materials.push_back(Material{"glass", {0.5f, 0.5f, 0.5f}, -1, pane_opacity});
  for (int32_t id = kFloor; id <= kPane; ++id) {
    Instance inst;
    inst.id = id;
    scene.instances.push_back(inst);
  }
  const float x = kHalfX, z = kHalfZ, h = kTop;
  const Vec2f o{0, 0};
  addQuad(scene, {-x, 0, -z}, {x, 0, -z}, {x, 0, z}, {-x, 0, z}, o, o, o, o, 0, kFloor);
  addQuad(scene, {-x, h, -z}, {x, h, -z}, {x, h, z}, {-x, h, z}, o, o, o, o, 0, kCeiling);
  addQuad(scene, {-x, 0, -z}, {x, 0, -z}, {x, h, -z}, {-x, h, -z}, {0, 0}, {1, 0}, {1, 1}, {0, 1},
          1, kFarWall);
  addQuad(scene, {-x, 0, z}, {x, 0, z}, {x, h, z}, {-x, h, z}, o, o, o, o, 2, kNearWall);
  addQuad(scene, {-x, 0, -z}, {-x, 0, z}, {-x, h, z}, {-x, h, -z}, o, o, o, o, 0, kLeftWall);
  addQuad(scene, {x, 0, -z}, {x, 0, z}, {x, h, z}, {x, h, -z}, o, o, o, o, 0, kRightWall);
  if (pane_opacity >= 0)
    addQuad(scene, {-x, 0, -1}, {x, 0, -1}, {x, h, -1}, {-x, h, -1}, o, o, o, o, 3, kPane);
  return scene;
}

struct Image {
  Camera camera;
  std::vector<uint8_t> rgb;
  std::vector<float> depth;
  std::vector<InstanceId> instance;
  float depthAt(int px, int py) const { return depth[py * camera.width + px]; }
  int32_t instanceAt(int px, int py) const { return instance[py * camera.width + px]; }
  const uint8_t* rgbAt(int px, int py) const { return &rgb[(py * camera.width + px) * 3]; }
};

Image render(const RenderScene& scene, const Pose& pose, Camera camera = {}) {
  Image im{camera, {}, {}, {}};
  const size_t n = static_cast<size_t>(camera.width) * camera.height;
  im.rgb.assign(n * 3, 0);
  im.depth.assign(n, -1.0f);
  im.instance.assign(n, kMaxInstanceId);
  renderView(camera, scene, pose, im.rgb, im.depth, im.instance);
  return im;
}

// Camera-space offsets of a pixel centre: the ray is forward + right * cx + up * cy.
float cxOf(const Camera& c, int px) {
  const float half = std::tan(0.5f * c.hfov_rad);
  return ((px + 0.5f) / c.width * 2.0f - 1.0f) * half;
}
float cyOf(const Camera& c, int py) {
  const float half = std::tan(0.5f * c.hfov_rad) * c.height / c.width;
  return (1.0f - (py + 0.5f) / c.height * 2.0f) * half;
}

TEST(RenderTest, DepthToAWallFacingTheCameraIsItsDistanceAtEveryPixel) {
  const RenderScene scene(boxRoom());
  const Camera cam;
  const Image im = render(scene, Pose{{0, 0, 0}, 0});
  // Pixels whose ray reaches the far wall inside its extent: |cx| * 3 < 2, 0 < 0.88 + cy * 3 < 2.5.
  int checked = 0;
  for (int py = 0; py < cam.height; py += 3) {
    for (int px = 0; px < cam.width; px += 3) {
      const float cx = cxOf(cam, px), cy = cyOf(cam, py);
      const float hit_x = cx * kHalfZ, hit_y = cam.camera_height + cy * kHalfZ;
      if (std::abs(hit_x) > kHalfX - 0.05f || hit_y < 0.05f || hit_y > kTop - 0.05f) continue;
      ASSERT_EQ(im.instanceAt(px, py), kFarWall) << px << "," << py;
      ASSERT_NEAR(im.depthAt(px, py), kHalfZ, 1e-3f) << px << "," << py;
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
  EXPECT_NEAR(im.depthAt(111, 111), kHalfZ, 1e-3f);
  EXPECT_NEAR(im.depthAt(112, 112), kHalfZ, 1e-3f);
}

TEST(RenderTest, DepthToASideWallIsAlongTheOpticalAxis) {
  const RenderScene scene(boxRoom());
  const Camera cam;
  // Standing 1 m left of centre and 5.5 m from the far wall, the right wall (x = 2) is 3 m away
  // sideways: a pixel with offset cx > 3 / 5.5 reaches it at z-depth 3 / cx.
  const Image im = render(scene, Pose{{-1, 0, 2.5f}, 0});
  for (int px : {200, 210, 223}) {
    const int py = 112;
    const float cx = cxOf(cam, px);
    ASSERT_EQ(im.instanceAt(px, py), kRightWall) << px;
    EXPECT_NEAR(im.depthAt(px, py), 3.0f / cx, 1e-3f) << px;
  }
}

TEST(RenderTest, HorizontalFieldOfViewPlacesTheWallCornerAtTheRightColumn) {
  const RenderScene scene(boxRoom());
  // From the centre, the far-right corner is at cx = 2 / 3 (33.7 degrees right of the axis).
  for (float hfov_deg : {90.0f, 79.0f}) {
    Camera cam;
    cam.hfov_rad = degToRad(hfov_deg);
    const Image im = render(scene, Pose{{0, 0, 0}, 0}, cam);
    const float half = std::tan(0.5f * cam.hfov_rad);
    const float edge = (2.0f / 3.0f + half) / (2.0f * half) * cam.width;  // in pixel units
    const int last_far = static_cast<int>(std::floor(edge - 0.5f));
    const int py = 100;
    EXPECT_EQ(im.instanceAt(last_far, py), kFarWall) << hfov_deg;
    EXPECT_EQ(im.instanceAt(last_far + 1, py), kRightWall) << hfov_deg;
    // Mirror image on the left.
    EXPECT_EQ(im.instanceAt(cam.width - 1 - last_far, py), kFarWall) << hfov_deg;
    EXPECT_EQ(im.instanceAt(cam.width - 2 - last_far, py), kLeftWall) << hfov_deg;
  }
}

TEST(RenderTest, VerticalFieldOfViewFollowsTheAspectRatio) {
  const RenderScene scene(boxRoom());
  Camera cam;
  cam.width = 160;
  cam.height = 120;  // vertical half-extent tan(45 deg) * 120 / 160 = 0.75
  const Image im = render(scene, Pose{{0, 0, 0}, 0}, cam);
  // The floor meets the far wall 0.88 m below the eye at 3 m: cy = -0.88 / 3.
  const float half_y = 0.75f, step_y = 2.0f * half_y / cam.height;
  const float edge = (half_y + cam.camera_height / kHalfZ) / step_y;
  const int last_wall = static_cast<int>(std::floor(edge - 0.5f));
  const int px = 80;
  EXPECT_EQ(im.instanceAt(px, last_wall), kFarWall);
  EXPECT_EQ(im.instanceAt(px, last_wall + 1), kFloor);
  // A floor pixel's z-depth is camera height / -cy.
  const int py = cam.height - 1;
  EXPECT_NEAR(im.depthAt(px, py), cam.camera_height / -cyOf(cam, py), 1e-3f);
  // The top row: the ceiling, 2.5 - 0.88 m above the eye.
  EXPECT_EQ(im.instanceAt(px, 0), kCeiling);
  EXPECT_NEAR(im.depthAt(px, 0), (kTop - cam.camera_height) / cyOf(cam, 0), 1e-3f);
}

TEST(RenderTest, YawTurnsLeftAboutUp) {
  const RenderScene scene(boxRoom());
  const int c = 112;
  const Image left = render(scene, Pose{{1.5f, 0, 0}, degToRad(90)});  // looks along -X
  EXPECT_EQ(left.instanceAt(c, c), kLeftWall);
  EXPECT_NEAR(left.depthAt(c, c), kHalfX + 1.5f, 1e-3f);
  const Image right = render(scene, Pose{{0, 0, 0}, degToRad(-90)});  // along +X
  EXPECT_EQ(right.instanceAt(c, c), kRightWall);
  const Image back = render(scene, Pose{{0, 0, 0.5f}, degToRad(180)});  // along +Z
  EXPECT_EQ(back.instanceAt(c, c), kNearWall);
  EXPECT_NEAR(back.depthAt(c, c), kHalfZ - 0.5f, 1e-3f);
  // Looking along -X from 3.5 m, the wall corners are at cx = +-3 / 3.5: the far wall (-Z) is
  // on the right-hand side of the image, the near wall on the left.
  EXPECT_EQ(left.instanceAt(223, c), kFarWall);
  EXPECT_EQ(left.instanceAt(0, c), kNearWall);
}

TEST(RenderTest, NothingHitGivesZeroDepthInstanceAndColour) {
  const RenderScene scene(boxRoom());
  const Image im = render(scene, Pose{{0, 0, 10}, degToRad(180)});  // outside, facing away
  for (size_t i = 0; i < im.depth.size(); ++i) {
    ASSERT_EQ(im.depth[i], 0.0f);
    ASSERT_EQ(im.instance[i], 0);
  }
  for (uint8_t v : im.rgb) ASSERT_EQ(v, 0);
}

TEST(RenderTest, CheckerSquaresAppearWhereTheTextureCoordinatesSay) {
  const RenderScene scene(boxRoom());
  const Camera cam;
  const Image im = render(scene, Pose{{0, 0, 0}, 0});
  int bright = 0, dark = 0;
  for (int py = 0; py < cam.height; ++py) {
    for (int px = 0; px < cam.width; ++px) {
      if (im.instanceAt(px, py) != kFarWall) continue;
      const float hit_x = cxOf(cam, px) * kHalfZ,
                  hit_y = cam.camera_height + cyOf(cam, py) * kHalfZ;
      const float u = (hit_x + kHalfX) / (2 * kHalfX), v = hit_y / kTop;
      const float tx = u * kCheckerSize, ty = (1 - v) * kCheckerSize;  // row 0 = top
      // Skip pixels within a texel of a square's edge, where bilinear filtering blends.
      const float ex = std::fmod(tx, kCheckerSquare), ey = std::fmod(ty, kCheckerSquare);
      if (ex < 1 || ex > kCheckerSquare - 1 || ey < 1 || ey > kCheckerSquare - 1) continue;
      const bool expect_bright =
          ((static_cast<int>(tx) / kCheckerSquare + static_cast<int>(ty) / kCheckerSquare) & 1);
      const uint8_t* p = im.rgbAt(px, py);
      // Bright texels are 6x the dark ones; any light level keeps them apart at this threshold.
      const bool is_bright = p[1] > 90;
      ASSERT_EQ(is_bright, expect_bright) << px << "," << py << " rgb " << int(p[0]);
      ++(expect_bright ? bright : dark);
    }
  }
  EXPECT_GT(bright, 1000);
  EXPECT_GT(dark, 1000);
}

TEST(RenderTest, UntexturedColourFollowsTheMaterial) {
  const RenderScene scene(boxRoom());
  const Image im = render(scene, Pose{{0, 0, 0}, degToRad(180)});  // the red near wall
  const uint8_t* p = im.rgbAt(112, 112);
  EXPECT_GT(p[0], 100);
  EXPECT_LT(p[1], p[0] / 2);
  EXPECT_LT(p[2], p[0] / 2);
  const uint8_t* floor = im.rgbAt(112, 220);  // grey floor: equal channels
  EXPECT_GT(floor[0], 40);
  EXPECT_EQ(floor[0], floor[1]);
  EXPECT_EQ(floor[1], floor[2]);
}

TEST(RenderTest, TransparentTrianglesAreLeftOut) {
  const RenderScene glass(boxRoom(0.2f));
  const RenderScene solid(boxRoom(1.0f));
  EXPECT_EQ(glass.triangleCount(), 12);
  EXPECT_EQ(solid.triangleCount(), 14);
  const Image seen_through = render(glass, Pose{{0, 0, 0}, 0});
  const Image blocked = render(solid, Pose{{0, 0, 0}, 0});
  EXPECT_EQ(seen_through.instanceAt(112, 112), kFarWall);
  EXPECT_NEAR(seen_through.depthAt(112, 112), kHalfZ, 1e-3f);
  EXPECT_EQ(blocked.instanceAt(112, 112), kPane);
  EXPECT_NEAR(blocked.depthAt(112, 112), 1.0f, 1e-3f);
}

// A table of `capacity` slots with the render columns, in the default box room.
struct World {
  Camera camera;
  Table table;
  explicit World(int32_t capacity, bool rgb = true, Camera camera_ = {})
      : camera(camera_), table(capacity) {
    addRenderColumns(camera, table, rgb);
    table.add(kTruePose);
    table.add(kActive);
    table.add(kSceneIndex);
  }
};

Pose poseNumber(int k) {
  // Fixed, varied poses inside the room.
  return Pose{{-1.5f + 0.37f * k, 0.0f, -2.0f + 0.55f * k}, 0.9f * k - 2.0f};
}

TEST(RenderTest, SystemOutputDoesNotDependOnThreadsOrBatch) {
  const RenderScene room(boxRoom(1.0f));
  const RenderScene* scenes[] = {&room};
  auto fill = [](World& w) {
    for (int32_t s = 0; s < w.table.capacity(); ++s) {
      w.table.get(kTruePose)[s] = poseNumber(s);
      w.table.get(kActive)[s] = 1;
    }
  };
  World one_thread(8), two_threads(8);
  fill(one_thread);
  fill(two_threads);
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    renderSystem(one_thread.camera, scenes, one_thread.table);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    renderSystem(two_threads.camera, scenes, two_threads.table);
  }
  auto same = [](auto a, auto b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin());
  };
  EXPECT_TRUE(same(one_thread.table.get(kRgb), two_threads.table.get(kRgb)));
  EXPECT_TRUE(same(one_thread.table.get(kDepth), two_threads.table.get(kDepth)));
  EXPECT_TRUE(same(one_thread.table.get(kInstance), two_threads.table.get(kInstance)));

  // Slot 5 of the batch against the same pose rendered alone, and through renderView.
  World alone(1);
  alone.table.get(kTruePose)[0] = poseNumber(5);
  alone.table.get(kActive)[0] = 1;
  renderSystem(alone.camera, scenes, alone.table);
  EXPECT_TRUE(same(alone.table.slot(kRgb, 0), two_threads.table.slot(kRgb, 5)));
  EXPECT_TRUE(same(alone.table.slot(kDepth, 0), two_threads.table.slot(kDepth, 5)));
  EXPECT_TRUE(same(alone.table.slot(kInstance, 0), two_threads.table.slot(kInstance, 5)));
  const Image view = render(room, poseNumber(5));
  EXPECT_TRUE(same(std::span<const uint8_t>(view.rgb), alone.table.slot(kRgb, 0)));
  EXPECT_TRUE(same(std::span<const float>(view.depth), alone.table.slot(kDepth, 0)));
}

TEST(RenderTest, SystemRendersEachSlotInItsSceneAndSkipsInactiveSlots) {
  const RenderScene room(boxRoom());
  const RenderScene pane(boxRoom(1.0f));
  const RenderScene* scenes[] = {&room, &pane};
  World w(3);
  for (int32_t s = 0; s < 3; ++s) w.table.get(kTruePose)[s] = Pose{{0, 0, 0}, 0};
  w.table.get(kActive)[0] = 1;
  w.table.get(kActive)[1] = 1;
  w.table.get(kActive)[2] = 0;
  w.table.get(kSceneIndex)[1] = 1;
  w.table.get(kSceneIndex)[2] = 7;  // inactive: never looked at
  renderSystem(w.camera, scenes, w.table);
  const int centre = 112 * 224 + 112;
  EXPECT_EQ(w.table.slot(kInstance, 0)[centre], kFarWall);
  EXPECT_EQ(w.table.slot(kInstance, 1)[centre], kPane);
  for (InstanceId v : w.table.slot(kInstance, 2)) ASSERT_EQ(v, 0);
  for (float v : w.table.slot(kDepth, 2)) ASSERT_EQ(v, 0.0f);

  // The intersect-only pass traces the same rays: its hit count is the rendered hit count.
  int64_t rendered_hits = 0;
  for (int32_t s = 0; s < 2; ++s)
    for (InstanceId v : w.table.slot(kInstance, s)) rendered_hits += v != 0;
  EXPECT_EQ(intersectSystem(w.camera, scenes, w.table), rendered_hits);
  EXPECT_EQ(rendered_hits, 2 * 224 * 224);  // inside a closed room every ray hits
}

// The system traces its views in an order of its own (by scene, then by where they look): every
// slot still gets the images of its own pose in its own scene.
TEST(RenderTest, SlotsTracedOutOfTheirOrderKeepTheirOwnImages) {
  const RenderScene room(boxRoom());
  const RenderScene pane(boxRoom(1.0f));
  const RenderScene* scenes[] = {&room, &pane};
  constexpr int32_t kSlots = 7;
  World batch(kSlots);
  for (int32_t s = 0; s < kSlots; ++s) {
    batch.table.get(kTruePose)[s] = poseNumber(kSlots - 1 - s);
    batch.table.get(kActive)[s] = 1;
    batch.table.get(kSceneIndex)[s] = (s + 1) % 2;  // scene 1 first in slot order
  }
  renderSystem(batch.camera, scenes, batch.table);
  int64_t hits = 0;
  for (int32_t s = 0; s < kSlots; ++s) {
    World alone(1);
    alone.table.get(kTruePose)[0] = batch.table.get(kTruePose)[s];
    alone.table.get(kActive)[0] = 1;
    alone.table.get(kSceneIndex)[0] = batch.table.get(kSceneIndex)[s];
    renderSystem(alone.camera, scenes, alone.table);
    auto same = [](auto a, auto b) { return std::equal(a.begin(), a.end(), b.begin(), b.end()); };
    EXPECT_TRUE(same(alone.table.slot(kRgb, 0), batch.table.slot(kRgb, s))) << "slot " << s;
    EXPECT_TRUE(same(alone.table.slot(kDepth, 0), batch.table.slot(kDepth, s))) << "slot " << s;
    EXPECT_TRUE(same(alone.table.slot(kInstance, 0), batch.table.slot(kInstance, s)))
        << "slot " << s;
    for (InstanceId v : batch.table.slot(kInstance, s)) hits += v != 0;
  }
  // The slots differ from one another, so a slot given another's images would show.
  EXPECT_FALSE(std::equal(batch.table.slot(kDepth, 0).begin(), batch.table.slot(kDepth, 0).end(),
                          batch.table.slot(kDepth, 2).begin()));
  EXPECT_EQ(intersectSystem(batch.camera, scenes, batch.table), hits);
}

TEST(RenderTest, OddImageSizesCoverEveryPixel) {
  const RenderScene scene(boxRoom());
  Camera cam;
  cam.width = 37;
  cam.height = 23;
  const Image im = render(scene, Pose{{0, 0, 0}, 0}, cam);
  for (size_t i = 0; i < im.depth.size(); ++i) {
    ASSERT_GT(im.depth[i], 0.0f) << i;
    ASSERT_GT(im.instance[i], 0) << i;
  }
}

TEST(RenderTest, BadScenesAndCamerasRaiseOneError) {
  Scene bad_vertex = boxRoom();
  bad_vertex.mesh.triangles[3][1] = 999;
  EXPECT_THROW(RenderScene{bad_vertex}, Error);
  Scene bad_material = boxRoom();
  bad_material.mesh.triangle_material[0] = 42;
  EXPECT_THROW(RenderScene{bad_material}, Error);
  Scene bad_texture = boxRoom();
  bad_texture.textures[0].rgb.pop_back();
  EXPECT_THROW(RenderScene{bad_texture}, Error);
  Scene bad_reference = boxRoom();
  bad_reference.materials[0].texture = 3;
  EXPECT_THROW(RenderScene{bad_reference}, Error);
  try {
    RenderScene{bad_vertex};
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "box-room");
  }

  Camera wide;
  wide.hfov_rad = degToRad(180);
  EXPECT_THROW(checkCamera(wide), Error);
  Camera empty;
  empty.width = 0;
  EXPECT_THROW(checkCamera(empty), Error);
  EXPECT_NO_THROW(checkCamera(Camera{}));
}

TEST(RenderTest, NonPowerOfTwoTexturesKeepTheirPattern) {
  // A 48-texel checker of 24-texel squares is resampled to 64: the two halves of the far wall
  // must still be dark (left) and bright (right) along a row in the texture's bottom half.
  Scene scene = boxRoom();
  Texture& t = scene.textures[0];
  t.width = t.height = 48;
  t.rgb.assign(48 * 48 * 3, 0);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 48; ++x)
      for (int c = 0; c < 3; ++c) t.rgb[(y * 48 + x) * 3 + c] = ((x / 24 + y / 24) & 1) ? 240 : 40;
  const RenderScene rs(scene);
  const Camera cam;
  const Image im = render(rs, Pose{{0, 0, 0}, 0});
  // Row through y = 0.6 m on the wall (v = 0.24, texture row 36: bottom half).
  const int py =
      static_cast<int>(std::round((1.0f - (0.6f - cam.camera_height) / kHalfZ) * 112 - 0.5f));
  const uint8_t* left = im.rgbAt(80, py);    // x = -0.80 m, u = 0.30
  const uint8_t* right = im.rgbAt(144, py);  // x = +0.86 m, u = 0.71
  ASSERT_EQ(im.instanceAt(80, py), kFarWall);
  EXPECT_GT(left[0], 90);  // bottom-left square: (0 + 1) & 1 = bright
  EXPECT_LT(right[0], 90);
}

// Images hold instance ids in 16 bits: a scene with a larger id is refused, naming it.
TEST(RenderTest, AnInstanceIdBeyondSixteenBitsIsRefused) {
  Scene scene = boxRoom(1.0f);
  scene.mesh.triangle_instance[0] = kMaxInstanceId + 1;
  try {
    const RenderScene render(scene);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("instance id 65536, outside 0..65535"), std::string::npos)
        << e.what();
  }
  scene.mesh.triangle_instance[0] = kMaxInstanceId;
  EXPECT_NO_THROW(RenderScene{scene});
}

// A camera whose tile rows end in a part of a trace and a part of a packet (37 pixels: 10 tiles,
// traced 4 + 4 + 2, the last one a column wide), and whose last tile row is a part of one too.
Camera oddCamera() {
  Camera camera;
  camera.width = 37;
  camera.height = 23;
  return camera;
}

// A table without kRgb gets the same depth and instance, from either kernel, and no colour.
TEST(RenderTest, WithoutRgbDepthAndInstanceAreTheSame) {
  const RenderScene room(boxRoom(1.0f));
  const RenderScene* scenes[] = {&room};
  for (const bool portable : {false, true})
    for (const Camera& camera : {Camera{}, oddCamera()}) {
      setPortableRenderKernels(portable);
      World coloured(6, true, camera), plain(6, false, camera);
      EXPECT_FALSE(plain.table.has(kRgb.name));
      EXPECT_FALSE(plain.table.has(kRgbWanted.name));
      EXPECT_EQ(coloured.table.bytesPerSlot() - plain.table.bytesPerSlot(),
                3 * coloured.camera.width * coloured.camera.height + 4);  // kRgb, kRgbWanted
      for (World* w : {&coloured, &plain}) {
        for (int32_t s = 0; s < 6; ++s) {
          w->table.get(kTruePose)[s] = poseNumber(s);
          w->table.get(kActive)[s] = 1;
        }
        renderSystem(w->camera, scenes, w->table);
      }
      const std::span<const float> depth = plain.table.get(kDepth);
      const std::span<const InstanceId> instance = plain.table.get(kInstance);
      EXPECT_TRUE(std::equal(depth.begin(), depth.end(), coloured.table.get(kDepth).begin()))
          << portable << " " << camera.width;
      EXPECT_TRUE(
          std::equal(instance.begin(), instance.end(), coloured.table.get(kInstance).begin()))
          << portable << " " << camera.width;
      EXPECT_GT(std::count(instance.begin(), instance.end(), kFarWall), 0);
    }
  setPortableRenderKernels(false);
}

// kRgbWanted picks the slots that get colour: theirs is the same as when every slot gets it,
// the others' kRgb is left alone, and every slot's depth and instance are the same.
TEST(RenderTest, OnlyTheSlotsThatWantColourGetIt) {
  const RenderScene room(boxRoom(1.0f));
  const RenderScene* scenes[] = {&room};
  World every(4), some(4);
  for (World* w : {&every, &some})
    for (int32_t s = 0; s < 4; ++s) {
      w->table.get(kTruePose)[s] = poseNumber(s);
      w->table.get(kActive)[s] = 1;
    }
  for (uint8_t& v : some.table.get(kRgb)) v = 7;
  some.table.get(kRgbWanted)[1] = some.table.get(kRgbWanted)[2] = 0;
  renderSystem(every.camera, scenes, every.table);
  renderSystem(some.camera, scenes, some.table);
  for (int32_t s = 0; s < 4; ++s) {
    const std::span<const uint8_t> rgb = some.table.slot(kRgb, s);
    if (s == 1 || s == 2) {
      EXPECT_TRUE(std::all_of(rgb.begin(), rgb.end(), [](uint8_t v) { return v == 7; })) << s;
    } else {
      EXPECT_TRUE(std::equal(rgb.begin(), rgb.end(), every.table.slot(kRgb, s).begin())) << s;
    }
    const std::span<const float> depth = some.table.slot(kDepth, s);
    EXPECT_TRUE(std::equal(depth.begin(), depth.end(), every.table.slot(kDepth, s).begin())) << s;
  }
}

// A texture of `size` x `size` texels alternating dark and bright texel by texel, or all of
// one value.
Texture fineChecker(int size) {
  Texture t;
  t.name = "fine checker";
  t.width = t.height = size;
  t.rgb.resize(static_cast<size_t>(size) * size * 3);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      for (int c = 0; c < 3; ++c)
        t.rgb[(static_cast<size_t>(y) * size + x) * 3 + c] = ((x + y) & 1) ? kBright : kDark;
  return t;
}
Texture uniformTexture(int size, uint8_t value) {
  Texture t = fineChecker(size);
  std::fill(t.rgb.begin(), t.rgb.end(), value);
  return t;
}

// The box room with the far wall's texture replaced (the pane, opaque, in front when asked).
Scene boxRoomWithFarTexture(Texture texture, float pane_opacity = -1.0f) {
  Scene scene = boxRoom(pane_opacity);
  scene.textures[0] = std::move(texture);
  return scene;
}

TEST(RenderTest, PortableKernelsMatchTheSimdOnes) {
  // The pane hides the far wall; without it the far wall's 256-texel checker is seen at
  // mipmap levels 0 to 2 from the poses.
  const RenderScene with_pane(boxRoom(1.0f));
  const RenderScene mipmapped(boxRoomWithFarTexture(fineChecker(256)));
  for (const Camera& camera : {Camera{}, oddCamera()})
    for (const RenderScene* scene : {&with_pane, &mipmapped})
      for (int k = 0; k < 6; ++k) {
        const Image simd = render(*scene, poseNumber(k), camera);
        setPortableRenderKernels(true);
        EXPECT_STREQ(renderKernelName(), "portable");
        const Image portable = render(*scene, poseNumber(k), camera);
        setPortableRenderKernels(false);
        // Same rays through the same BVH: identical depth and instance; colour to rounding.
        EXPECT_EQ(simd.depth, portable.depth);
        EXPECT_EQ(simd.instance, portable.instance);
        int max_diff = 0;
        for (size_t i = 0; i < simd.rgb.size(); ++i)
          max_diff = std::max(max_diff, std::abs(int(simd.rgb[i]) - int(portable.rgb[i])));
        EXPECT_LE(max_diff, 1) << k;
      }
}

// The far wall's pixels of an image, as (pixel, green value) pairs, away from its edges.
std::vector<std::pair<int, int>> farWallGreens(const Image& im) {
  std::vector<std::pair<int, int>> out;
  const int w = im.camera.width, h = im.camera.height;
  for (int py = 1; py + 1 < h; ++py)
    for (int px = 1; px + 1 < w; ++px) {
      bool inside = true;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) inside &= im.instanceAt(px + dx, py + dy) == kFarWall;
      if (inside) out.emplace_back(py * w + px, im.rgbAt(px, py)[1]);
    }
  return out;
}

TEST(RenderTest, ADistantTextureIsSampledFromItsMipmapInLinearLight) {
  // 256 texels over the 4 x 2.5 m wall, seen face on from 3 m: a pixel (2/224 wide at unit
  // distance) covers 9 * (2/224)^2 * (64 * 102.4) = 4.7 texels, which is level 1 (2 to 8).
  // Every texel of level 1 and below is the linear mean of dark and bright texels:
  // sqrt((2 * 40^2 + 2 * 240^2) / 4) = 172.05, so the wall must be drawn exactly as a wall of
  // 172 everywhere: without a mipmap it would alias into a pattern of dark and bright.
  const RenderScene checker(boxRoomWithFarTexture(fineChecker(256)));
  const RenderScene grey(boxRoomWithFarTexture(uniformTexture(256, 172)));
  const Pose far{{0, 0, 0}, 0};
  for (bool portable : {false, true}) {
    setPortableRenderKernels(portable);
    const Image a = render(checker, far), b = render(grey, far);
    setPortableRenderKernels(false);
    const auto wall = farWallGreens(a);
    ASSERT_GT(wall.size(), 5000u);
    for (const auto& [pixel, green] : wall) ASSERT_EQ(green, b.rgb[pixel * 3 + 1]) << pixel;
  }
}

TEST(RenderTest, ANearTextureKeepsItsTexels) {
  // From 1.5 m a pixel covers 4.7 / 4 = 1.2 texels, under the 2 of level 1: level 0, where
  // the checker's texels are still seen, dark and bright.
  const RenderScene checker(boxRoomWithFarTexture(fineChecker(256)));
  const Image near = render(checker, Pose{{0, 0, -1.5f}, 0});
  const auto wall = farWallGreens(near);
  ASSERT_GT(wall.size(), 5000u);
  int darkest = 255, brightest = 0;
  for (const auto& [pixel, green] : wall) {
    darkest = std::min(darkest, green);
    brightest = std::max(brightest, green);
  }
  EXPECT_LT(darkest, 90);
  EXPECT_GT(brightest, 160);
}

// failure_check's measure of a forward step, made by render as it replaces the frame (no copy
// of the previous frame) and by failure_check from the kept copy: block for block the same
// bits, so the same judgement, with either kernel. Slot 0 steps towards the far wall, slot 1
// is against the near wall and does not move (a failed step), slot 2 turned (not judged).
TEST(RenderTest, RenderMeasuresTheDepthChangeOfAForwardStepAsFailureCheckDoes) {
  const RenderScene scene(boxRoom());
  const RenderScene* scenes[] = {&scene};
  const Pose before[] = {{{0, 0, 0}, 0}, {{0, 0, 2.7f}, degToRad(180)}, {{0, 0, 0}, 0}};
  const Pose after[] = {{{0, 0, -0.25f}, 0}, {{0, 0, 2.7f}, degToRad(180)}, {{0, 0, 0}, 0.5f}};
  const int32_t forward = static_cast<int32_t>(Action::kMoveForward);
  const int32_t executed[] = {forward, forward, static_cast<int32_t>(Action::kTurnLeft)};
  for (bool portable : {false, true}) {
    setPortableRenderKernels(portable);
    World measured(3, false), kept(3, false);
    addFailureCheckColumns(measured.table, PreviousFrame::kMeasuredByRender);
    addFailureCheckColumns(kept.table);
    EXPECT_FALSE(measured.table.has(kPreviousDepth.name));
    EXPECT_TRUE(kept.table.has(kPreviousDepth.name));
    Config config;
    for (World* w : {&measured, &kept}) {
      for (int32_t s = 0; s < 3; ++s) {
        resetFailureCheck(w->table, s);
        w->table.get(kActive)[s] = 1;
        w->table.get(kTruePose)[s] = before[s];
      }
      renderSystem(w->camera, scenes, w->table);
      failureCheckSystem(config, w->table);  // the first frame: kept, never judged
      for (int32_t s = 0; s < 3; ++s) {
        w->table.get(kTruePose)[s] = after[s];
        w->table.get(kExecutedAction)[s] = executed[s];
      }
      renderSystem(w->camera, scenes, w->table);
    }
    // The kept copy's blocks, as failure_check sums them.
    const std::span<const float> depth = kept.table.get(kDepth);
    const std::span<const float> previous = kept.table.get(kPreviousDepth);
    const size_t width = 224, pixels = 224 * 224;
    for (int32_t s = 0; s < 2; ++s) {
      const std::span<const DepthChange> blocks = measured.table.slot(kDepthChange, s);
      ASSERT_EQ(blocks.size(), 56u);
      for (size_t b = 0; b < blocks.size(); ++b) {
        const size_t first = s * pixels + b * kDepthChangeRows * width;
        const DepthChange expected =
            depthChange(depth.data() + first, previous.data() + first, kDepthChangeRows * width);
        EXPECT_EQ(std::memcmp(&blocks[b], &expected, sizeof(DepthChange)), 0) << s << " " << b;
      }
    }
    EXPECT_GT(measured.table.slot(kDepthChange, 0)[28].sum, 0.0) << "the far wall came nearer";
    EXPECT_EQ(measured.table.slot(kDepthChange, 1)[28].sum, 0.0) << "nothing moved";
    EXPECT_GT(measured.table.slot(kDepthChange, 1)[28].count, 0.0);
    failureCheckSystem(config, measured.table);
    failureCheckSystem(config, kept.table);
    for (int32_t s = 0; s < 3; ++s)
      EXPECT_EQ(measured.table.get(kActionFailed)[s], kept.table.get(kActionFailed)[s]) << s;
    EXPECT_EQ(kept.table.get(kActionFailed)[0], 0);
    EXPECT_EQ(kept.table.get(kActionFailed)[1], 1);
    EXPECT_EQ(kept.table.get(kActionFailed)[2], 0);
    setPortableRenderKernels(false);
  }
}

}  // namespace
}  // namespace cow

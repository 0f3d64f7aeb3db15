// GLB scenes end to end: houses exported with cow scenes export-glb run the same episodes to the
// same results as their specs; an HM3D-style scan (with its annotations) is imported, gets
// episodes sampled and evaluated; one without annotations is navigable and renderable and says it
// has no goals; bad files are one line and exit code 2.
#include <algorithm>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/house.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/scene_builder.hpp"
#include "tests/scenes/glb_scan.hpp"
#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;

class GlbTest : public cow::testing::SmallDatasetTest {
 public:
  GlbTest() : SmallDatasetTest(2, 6) {}
};

TEST_F(GlbTest, ExportedHousesRunTheirEpisodesToTheSameResults) {
  const fs::path glbs = dir_ / "glbs";
  fs::create_directories(glbs);
  for (const char* name : {"robothor-like_val_0000", "robothor-like_val_0001"}) {
    const Result r =
        cow("scenes export-glb " + (houses() / (std::string(name) + ".json")).string() + " --out " +
            (glbs / (std::string(name) + ".glb")).string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("instances"), std::string::npos) << r.out;
  }
  const auto eval = [&](const fs::path& houses, const std::string& run) {
    return cow("eval --preset robothor-like --episodes " + dataset().string() + " --houses " +
               houses.string() + " --out " + (dir_ / run).string());
  };
  const Result from_specs = eval(houses(), "specs");
  ASSERT_EQ(from_specs.exit_code, 0) << from_specs.err;
  const Result from_glbs = eval(glbs, "glbs");
  ASSERT_EQ(from_glbs.exit_code, 0) << from_glbs.err;
  const auto a = cow::testing::sortedResultLines(dir_ / "specs" / "episodes.jsonl");
  const auto b = cow::testing::sortedResultLines(dir_ / "glbs" / "episodes.jsonl");
  ASSERT_EQ(a.size(), 12u);
  EXPECT_EQ(a, b);

  // What an agent sees is the same picture.
  for (const auto& [house, prefix] :
       {std::pair{houses() / "robothor-like_val_0000.json", dir_ / "spec"},
        std::pair{glbs / "robothor-like_val_0000.glb", dir_ / "glb"}}) {
    const Result r = cow("render " + house.string() +
                         " --pose 2,2,30 --width 96 --height 72 --out " + prefix.string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  EXPECT_EQ(readFile(dir_ / "spec_rgb.png"), readFile(dir_ / "glb_rgb.png"));
  EXPECT_EQ(readFile(dir_ / "spec_instance.png"), readFile(dir_ / "glb_instance.png"));

  // Bad files: one line naming the file, exit code 2, nothing written.
  const fs::path truncated = dir_ / "truncated.glb";
  fs::copy_file(glbs / "robothor-like_val_0000.glb", truncated);
  fs::resize_file(truncated, 1000);
  for (const std::string& args :
       {"scenes import-glb " + truncated.string() + " --out " + (dir_ / "t").string(),
        "render " + truncated.string() + " --out " + (dir_ / "x").string(),
        "scenes export-glb " + (houses() / "robothor-like_val_0000.json").string() + " --out " +
            (dir_ / "t.gltf").string()}) {
    const Result r = cow(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "t")) << args;
  }
}

TEST_F(GlbTest, AnAnnotatedScanIsAHouse) {
  const cow::Catalog catalog = cow::Catalog::open();
  const cow::Scene house = cow::buildScene(
      cow::generateHouse(catalog, cow::CategoryTable::load(), "habitat-like", "val", 2), catalog);
  const fs::path scans = dir_ / "scans";
  fs::create_directories(scans);
  const cow::testing::Scan scan = cow::testing::writeScan(house, scans);

  // Imported: a GLB of our own with every object's instance and category.
  const fs::path houses = dir_ / "imported";
  const Result imported =
      cow("scenes import-glb " + scan.glb.string() + " --out " + houses.string());
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  EXPECT_NE(imported.out.find("objects from " + scan.annotations.objects.string()),
            std::string::npos)
      << imported.out;
  EXPECT_NE(imported.out.find("sofa"), std::string::npos) << imported.out;
  ASSERT_TRUE(fs::exists(houses / "scan.basis.glb"));

  // Episodes are sampled as for any house, and evaluated; from the raw scan folder too (the
  // annotations found beside the scan), with the same results.
  const fs::path episodes = dir_ / "scan_episodes.json.gz";
  const Result gen = cow("episodes gen --preset habitat-like --split val --houses " +
                         houses.string() + " --per-house 4 --out " + episodes.string());
  ASSERT_EQ(gen.exit_code, 0) << gen.err;
  for (const auto& [dir, run] : {std::pair{houses, "imported_run"}, std::pair{scans, "scan_run"}}) {
    const Result eval = cow("eval --preset habitat-like --episodes " + episodes.string() +
                            " --houses " + dir.string() + " --out " + (dir_ / run).string());
    ASSERT_EQ(eval.exit_code, 0) << eval.err;
  }
  const auto a = cow::testing::sortedResultLines(dir_ / "imported_run" / "episodes.jsonl");
  ASSERT_EQ(a.size(), 4u);
  EXPECT_EQ(a, cow::testing::sortedResultLines(dir_ / "scan_run" / "episodes.jsonl"));

  // Without its annotations: navigable and renderable, said to have no goals, once.
  fs::remove(scan.annotations.objects);
  const Result bare =
      cow("scenes import-glb " + scan.glb.string() + " --out " + (dir_ / "bare").string());
  ASSERT_EQ(bare.exit_code, 0) << bare.err;
  EXPECT_NE(bare.out.find("no annotations: no goals"), std::string::npos) << bare.out;
  const Result render = cow("render " + scan.glb.string() + " --width 64 --height 48 --out " +
                            (dir_ / "bare_view").string());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  size_t said = 0;
  for (size_t at = render.err.find("no object annotations"); at != std::string::npos;
       at = render.err.find("no object annotations", at + 1))
    ++said;
  EXPECT_EQ(said, 1u) << render.err;
}

}  // namespace

#include "engine/table.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace cow {
namespace {

struct Velocity {
  float v[3];
};

constexpr ColumnKey<uint8_t> kRgb{"rgb"};
constexpr ColumnKey<float> kDepth{"depth"};
constexpr ColumnKey<int32_t> kActive{"active"};
constexpr ColumnKey<Velocity> kVelocity{"velocity"};

TEST(Table, ImageColumnIsContiguousOverTheBatch) {
  constexpr int32_t kB = 5, kH = 3, kW = 7, kC = 3;
  Table table(kB);
  std::span<uint8_t> rgb = table.add(kRgb, {kH, kW, kC});
  ASSERT_EQ(rgb.size(), static_cast<size_t>(kB * kH * kW * kC));
  for (int32_t s = 0; s < kB; ++s) {
    std::span<uint8_t> slot = table.slot(kRgb, s);
    EXPECT_EQ(slot.size(), static_cast<size_t>(kH * kW * kC));
    // Slot s starts at s*H*W*C in the one buffer.
    EXPECT_EQ(slot.data(), rgb.data() + static_cast<ptrdiff_t>(s) * kH * kW * kC);
    for (uint8_t& x : slot) x = static_cast<uint8_t>(s + 1);
  }
  // Writes through slots land where the whole-column view says.
  EXPECT_EQ(rgb[0], 1);
  EXPECT_EQ(rgb[static_cast<size_t>(kH * kW * kC) - 1], 1);
  EXPECT_EQ(rgb[static_cast<size_t>(kH * kW * kC)], 2);
  EXPECT_EQ(rgb.back(), kB);
}

TEST(Table, ColumnsAreZeroedAndAligned) {
  Table table(3);
  std::span<float> depth = table.add(kDepth, {4, 5});
  std::span<Velocity> vel = table.add(kVelocity);
  std::span<int32_t> active = table.add(kActive);
  for (float d : depth) EXPECT_EQ(d, 0.0f);
  for (const Velocity& v : vel) EXPECT_EQ(v.v[0] + v.v[1] + v.v[2], 0.0f);
  for (int32_t a : active) EXPECT_EQ(a, 0);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(depth.data()) % 64, 0u);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(vel.data()) % 64, 0u);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(active.data()) % 64, 0u);
}

TEST(Table, InfoDescribesShapeAndType) {
  Table table(4);
  table.add(kDepth, {6, 8});
  table.add(kVelocity);
  const ColumnInfo& depth = table.info("depth");
  EXPECT_EQ(depth.name, "depth");
  EXPECT_EQ(depth.dtype, "float32");
  EXPECT_EQ(depth.element_size, sizeof(float));
  EXPECT_EQ(depth.slot_shape, (std::vector<int64_t>{6, 8}));
  EXPECT_EQ(depth.elements_per_slot, 48);
  const ColumnInfo& vel = table.info("velocity");
  EXPECT_EQ(vel.dtype, "struct");
  EXPECT_EQ(vel.element_size, sizeof(Velocity));
  EXPECT_TRUE(vel.slot_shape.empty());
  EXPECT_EQ(vel.elements_per_slot, 1);
  EXPECT_EQ(table.data("depth"), static_cast<const void*>(table.get(kDepth).data()));
}

TEST(Table, NamesInOrderAndHas) {
  Table table(2);
  table.add(kActive);
  table.add(kRgb, {2, 2, 3});
  table.add(kDepth, {2, 2});
  EXPECT_EQ(table.columnNames(), (std::vector<std::string>{"active", "rgb", "depth"}));
  EXPECT_TRUE(table.has("rgb"));
  EXPECT_FALSE(table.has("instance"));
  EXPECT_EQ(table.capacity(), 2);
}

TEST(Table, ConstViewsSeeTheSameData) {
  Table table(3);
  table.add(kActive)[2] = 7;
  const Table& ct = table;
  EXPECT_EQ(ct.get(kActive)[2], 7);
  EXPECT_EQ(ct.slot(kActive, 2)[0], 7);
}

using TableDeathTest = ::testing::Test;

TEST_F(TableDeathTest, WrongTypeIsAProgrammerError) {
  Table table(2);
  table.add(kActive);
  constexpr ColumnKey<float> kActiveAsFloat{"active"};
  EXPECT_DEATH(table.get(kActiveAsFloat), "internal error");
}

TEST_F(TableDeathTest, MissingColumnAndDuplicateAreProgrammerErrors) {
  Table table(2);
  EXPECT_DEATH(table.get(kDepth), "internal error");
  table.add(kActive);
  EXPECT_DEATH(table.add(kActive), "internal error");
}

TEST(ActiveSlots, GathersNonZeroFlagsAscending) {
  const std::vector<int32_t> flags = {0, 1, 1, 0, 5, 0, 1};
  std::vector<int32_t> out(flags.size(), -1);
  EXPECT_EQ(activeSlots(flags, out), 4);
  EXPECT_EQ(std::vector<int32_t>(out.begin(), out.begin() + 4), (std::vector<int32_t>{1, 2, 4, 6}));

  std::vector<int32_t> vec;
  vec.reserve(flags.size());
  const int32_t* before = vec.data();
  collectActiveSlots(flags, vec);
  EXPECT_EQ(vec, (std::vector<int32_t>{1, 2, 4, 6}));
  EXPECT_EQ(vec.data(), before);  // no reallocation once reserved
  collectActiveSlots(std::vector<int32_t>(7, 0), vec);
  EXPECT_TRUE(vec.empty());
}

TEST(ActiveSlots, ReadsATableColumn) {
  Table table(4);
  std::span<int32_t> active = table.add(kActive);
  active[3] = 1;
  active[0] = 1;
  std::vector<int32_t> slots;
  collectActiveSlots(std::span<const int32_t>(table.get(kActive)), slots);
  EXPECT_EQ(slots, (std::vector<int32_t>{0, 3}));
}

}  // namespace
}  // namespace cow

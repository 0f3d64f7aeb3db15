// The agent table: a world of `capacity` slots (one episode runs in a slot), each component a
// column = one contiguous array over all slots. Image-like components are columns too, with a
// fixed per-slot shape, so `rgb` for the whole batch is one [B,H,W,3] uint8 buffer that a batched
// ViT, a video writer or a Python binding reads without copying.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <typeindex>
#include <vector>

#include "engine/error.hpp"

namespace cow {

// A typed handle naming a column; component headers declare them as `inline constexpr`.
template <class T>
struct ColumnKey {
  std::string_view name;
};

// What a column holds, for exporting it as a tensor: element type name and per-slot shape.
struct ColumnInfo {
  std::string name;
  std::string dtype;  // "uint8", "int32", "float32", ... or the struct name for plain structs
  size_t element_size = 0;
  std::vector<int64_t> slot_shape;  // per slot, e.g. {H, W, 3}; {} for one element per slot
  int64_t elements_per_slot = 1;
};

class Table {
 public:
  explicit Table(int32_t capacity);
  ~Table();
  Table(const Table&) = delete;
  Table& operator=(const Table&) = delete;

  int32_t capacity() const { return capacity_; }

  // Adds a zero-initialised column of capacity * prod(slot_shape) elements of T.
  // Adding a name twice is a programmer error.
  template <class T>
  std::span<T> add(ColumnKey<T> key, std::vector<int64_t> slot_shape = {}) {
    static_assert(std::is_trivially_copyable_v<T>, "components are plain structs");
    Column& c =
        addRaw(key.name, typeid(T), sizeof(T), alignof(T), dtypeName<T>(), std::move(slot_shape));
    return {reinterpret_cast<T*>(c.data.get()), c.size()};
  }

  bool has(std::string_view name) const { return find(name) != nullptr; }

  // The whole column, slot-major: slot s owns elements [s * perSlot, (s + 1) * perSlot).
  template <class T>
  std::span<T> get(ColumnKey<T> key) {
    Column& c = checked(key.name, typeid(T));
    return {reinterpret_cast<T*>(c.data.get()), c.size()};
  }
  template <class T>
  std::span<const T> get(ColumnKey<T> key) const {
    const Column& c = const_cast<Table*>(this)->checked(key.name, typeid(T));
    return {reinterpret_cast<const T*>(c.data.get()), c.size()};
  }

  // One slot's elements of a column.
  template <class T>
  std::span<T> slot(ColumnKey<T> key, int32_t s) {
    Column& c = checked(key.name, typeid(T));
    COW_ASSERT(s >= 0 && s < capacity_);
    const size_t n = static_cast<size_t>(c.info.elements_per_slot);
    return {reinterpret_cast<T*>(c.data.get()) + n * static_cast<size_t>(s), n};
  }
  template <class T>
  std::span<const T> slot(ColumnKey<T> key, int32_t s) const {
    return const_cast<Table*>(this)->slot(key, s);
  }

  // Raw, untyped view of a column for exporters.
  const ColumnInfo& info(std::string_view name) const;
  // Bytes one slot takes over every column (the table holds capacity() times this).
  int64_t bytesPerSlot() const;
  const void* data(std::string_view name) const;
  std::vector<std::string> columnNames() const;  // in the order they were added

 private:
  struct Column {
    ColumnInfo info;
    std::type_index type{typeid(void)};
    std::unique_ptr<std::byte[], void (*)(std::byte*)> data{nullptr, nullptr};
    size_t count = 0;
    size_t size() const { return count; }
  };

  template <class T>
  static std::string dtypeName() {
    if constexpr (std::is_same_v<T, uint8_t>)
      return "uint8";
    else if constexpr (std::is_same_v<T, int8_t>)
      return "int8";
    else if constexpr (std::is_same_v<T, uint16_t>)
      return "uint16";
    else if constexpr (std::is_same_v<T, int16_t>)
      return "int16";
    else if constexpr (std::is_same_v<T, int32_t>)
      return "int32";
    else if constexpr (std::is_same_v<T, uint32_t>)
      return "uint32";
    else if constexpr (std::is_same_v<T, int64_t>)
      return "int64";
    else if constexpr (std::is_same_v<T, uint64_t>)
      return "uint64";
    else if constexpr (std::is_same_v<T, float>)
      return "float32";
    else if constexpr (std::is_same_v<T, double>)
      return "float64";
    else
      return "struct";
  }

  Column& addRaw(std::string_view name, std::type_index type, size_t size, size_t align,
                 std::string dtype, std::vector<int64_t> slot_shape);
  Column& checked(std::string_view name, std::type_index type);
  const Column* find(std::string_view name) const;

  int32_t capacity_;
  std::vector<std::unique_ptr<Column>> columns_;
};

// Gathers the slots whose flag is non-zero (an `int32_t` column such as `active`), ascending,
// into `out` (capacity >= flags.size()); returns how many. Allocation-free, for per-tick use.
inline int32_t activeSlots(std::span<const int32_t> flags, std::span<int32_t> out) {
  COW_ASSERT(out.size() >= flags.size());
  int32_t n = 0;
  for (size_t s = 0; s < flags.size(); ++s)
    if (flags[s] != 0) out[static_cast<size_t>(n++)] = static_cast<int32_t>(s);
  return n;
}

// The same into a vector; it keeps its capacity, so a vector reserved once never reallocates.
inline void collectActiveSlots(std::span<const int32_t> flags, std::vector<int32_t>& out) {
  out.clear();
  for (size_t s = 0; s < flags.size(); ++s)
    if (flags[s] != 0) out.push_back(static_cast<int32_t>(s));
}

}  // namespace cow

#include "engine/table.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <new>

namespace cow {

Table::Table(int32_t capacity) : capacity_(capacity) { COW_ASSERT(capacity > 0); }
Table::~Table() = default;

Table::Column& Table::addRaw(std::string_view name, std::type_index type, size_t size, size_t align,
                             std::string dtype, std::vector<int64_t> slot_shape) {
  COW_ASSERT(find(name) == nullptr);
  auto c = std::make_unique<Column>();
  c->info.name = std::string(name);
  c->info.dtype = std::move(dtype);
  c->info.element_size = size;
  int64_t per_slot = 1;
  for (int64_t d : slot_shape) {
    COW_ASSERT(d > 0);
    per_slot *= d;
  }
  c->info.slot_shape = std::move(slot_shape);
  c->info.elements_per_slot = per_slot;
  c->type = type;
  c->count = static_cast<size_t>(per_slot) * static_cast<size_t>(capacity_);
  // 64-byte alignment so each image column starts on a cache line (and an AVX-512 vector).
  const size_t alignment = std::max<size_t>(64, align);
  const size_t bytes = ((c->count * size + alignment - 1) / alignment) * alignment;
  auto* p = static_cast<std::byte*>(std::aligned_alloc(alignment, bytes));
  if (p == nullptr) throw std::bad_alloc();
  std::memset(p, 0, bytes);
  c->data = {p, [](std::byte* q) { std::free(q); }};
  columns_.push_back(std::move(c));
  return *columns_.back();
}

const Table::Column* Table::find(std::string_view name) const {
  for (const auto& c : columns_)
    if (c->info.name == name) return c.get();
  return nullptr;
}

Table::Column& Table::checked(std::string_view name, std::type_index type) {
  auto* c = const_cast<Column*>(find(name));
  COW_ASSERT(c != nullptr);
  COW_ASSERT(c->type == type);
  return *c;
}

const ColumnInfo& Table::info(std::string_view name) const {
  const Column* c = find(name);
  COW_ASSERT(c != nullptr);
  return c->info;
}

const void* Table::data(std::string_view name) const {
  const Column* c = find(name);
  COW_ASSERT(c != nullptr);
  return c->data.get();
}

std::vector<std::string> Table::columnNames() const {
  std::vector<std::string> names;
  for (const auto& c : columns_) names.push_back(c->info.name);
  return names;
}

int64_t Table::bytesPerSlot() const {
  int64_t bytes = 0;
  for (const std::string& name : columnNames()) {
    const ColumnInfo& c = info(name);
    bytes += c.elements_per_slot * static_cast<int64_t>(c.element_size);
  }
  return bytes;
}

}  // namespace cow

// Singletons shared by every slot (loaded scenes, navmeshes, the CLIP model, the text-feature
// cache, the config), keyed by their type. Filled before the first tick; read-only during one.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <typeindex>
#include <utility>
#include <vector>

#include "engine/error.hpp"

namespace cow {

class Resources {
 public:
  Resources() = default;
  ~Resources() {
    // Destroyed newest first, so a resource built from an older one outlives nothing it uses.
    while (!entries_.empty()) entries_.pop_back();
  }
  Resources(const Resources&) = delete;
  Resources& operator=(const Resources&) = delete;

  // Constructs the one T. Emplacing a type twice is a programmer error: references handed out
  // to the first would dangle. The returned reference stays valid until erase<T>().
  template <class T, class... Args>
  T& emplace(Args&&... args) {
    COW_ASSERT(find<T>() == nullptr);
    auto owned = std::make_unique<T>(std::forward<Args>(args)...);
    T* raw = owned.get();
    entries_.push_back(
        Entry{typeid(T), Holder(owned.release(), [](void* p) { delete static_cast<T*>(p); })});
    return *raw;
  }

  // The T that must be there; its absence is a bug in how the run was set up.
  template <class T>
  T& get() {
    T* p = find<T>();
    if (p == nullptr) missing(typeid(T).name());
    return *p;
  }
  template <class T>
  const T& get() const {
    return const_cast<Resources*>(this)->get<T>();
  }

  // The T, or nullptr when none was emplaced.
  template <class T>
  T* find() {
    for (Entry& e : entries_)
      if (e.type == typeid(T)) return static_cast<T*>(e.value.get());
    return nullptr;
  }
  template <class T>
  const T* find() const {
    return const_cast<Resources*>(this)->find<T>();
  }

  template <class T>
  bool has() const {
    return find<T>() != nullptr;
  }

  // Destroys the T if there is one; returns whether there was.
  template <class T>
  bool erase() {
    for (auto it = entries_.begin(); it != entries_.end(); ++it)
      if (it->type == typeid(T)) {
        entries_.erase(it);
        return true;
      }
    return false;
  }

  size_t size() const { return entries_.size(); }

 private:
  using Holder = std::unique_ptr<void, void (*)(void*)>;
  struct Entry {
    std::type_index type;
    Holder value;
  };

  [[noreturn]] static void missing(const char* type_name) {
    std::fprintf(stderr, "cow: internal error: resource %s was never emplaced\n", type_name);
    std::abort();
  }

  // A handful of entries: a linear scan beats hashing and keeps emplace order for destruction.
  std::vector<Entry> entries_;
};

}  // namespace cow

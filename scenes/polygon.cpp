#include "scenes/polygon.hpp"

namespace cow {
namespace {

float cross(Vec2f o, Vec2f a, Vec2f b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

}  // namespace

float signedArea2(std::span<const Vec2f> polygon) {
  float area2 = 0;
  for (size_t i = 0; i < polygon.size(); ++i) {
    const Vec2f a = polygon[i], b = polygon[(i + 1) % polygon.size()];
    area2 += a.x * b.y - b.x * a.y;
  }
  return area2;
}

bool pointInPolygon(std::span<const Vec2f> polygon, Vec2f p) {
  bool inside = false;
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Vec2f a = polygon[i], b = polygon[j];
    if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x)
      inside = !inside;
  }
  return inside;
}

bool isConvex(std::span<const Vec2f> polygon) {
  const size_t n = polygon.size();
  bool positive = false, negative = false;
  for (size_t i = 0; i < n; ++i) {
    const float c = cross(polygon[i], polygon[(i + 1) % n], polygon[(i + 2) % n]);
    positive |= c > 0;
    negative |= c < 0;
  }
  return !(positive && negative);
}

std::vector<std::array<uint32_t, 3>> triangulatePolygon(std::span<const Vec2f> polygon) {
  std::vector<std::array<uint32_t, 3>> triangles;
  const uint32_t n = static_cast<uint32_t>(polygon.size());
  if (n < 3) return triangles;
  if (isConvex(polygon)) {
    for (uint32_t i = 1; i + 1 < n; ++i) triangles.push_back({0, i, i + 1});
    return triangles;
  }
  // Ear clipping: a corner turning the polygon's way, with no other corner inside its
  // triangle, is cut off. O(n^3) at worst, for outlines of a few dozen corners.
  const float orientation = signedArea2(polygon) < 0 ? -1.0f : 1.0f;
  std::vector<uint32_t> left(n);
  for (uint32_t i = 0; i < n; ++i) left[i] = i;
  auto inside = [&](Vec2f p, Vec2f a, Vec2f b, Vec2f c) {
    return orientation * cross(a, b, p) >= 0 && orientation * cross(b, c, p) >= 0 &&
           orientation * cross(c, a, p) >= 0;
  };
  while (left.size() > 3) {
    bool cut = false;
    for (size_t k = 0; k < left.size() && !cut; ++k) {
      const uint32_t ia = left[(k + left.size() - 1) % left.size()], ib = left[k],
                     ic = left[(k + 1) % left.size()];
      const Vec2f a = polygon[ia], b = polygon[ib], c = polygon[ic];
      if (orientation * cross(a, b, c) <= 0) continue;  // reflex or flat corner
      bool empty = true;
      for (uint32_t other : left) {
        if (other == ia || other == ib || other == ic) continue;
        const Vec2f p = polygon[other];
        // A corner at one of the ear's own points (an outline touching itself) does not count.
        if ((p.x == a.x && p.y == a.y) || (p.x == c.x && p.y == c.y)) continue;
        if (inside(p, a, b, c)) {
          empty = false;
          break;
        }
      }
      if (!empty) continue;
      triangles.push_back({ia, ib, ic});
      left.erase(left.begin() + static_cast<std::ptrdiff_t>(k));
      cut = true;
    }
    if (!cut) {
      // Only flat corners remain, or the outline crosses itself: drop a flat corner and go on.
      bool dropped = false;
      for (size_t k = 0; k < left.size() && !dropped; ++k) {
        const Vec2f a = polygon[left[(k + left.size() - 1) % left.size()]], b = polygon[left[k]],
                    c = polygon[left[(k + 1) % left.size()]];
        if (cross(a, b, c) == 0) {
          left.erase(left.begin() + static_cast<std::ptrdiff_t>(k));
          dropped = true;
        }
      }
      if (!dropped) return triangles;
    }
  }
  if (orientation * cross(polygon[left[0]], polygon[left[1]], polygon[left[2]]) > 0)
    triangles.push_back({left[0], left[1], left[2]});
  return triangles;
}

}  // namespace cow

// Simple polygons on the floor plan, (x, z) metres: area, containment and triangulation of the
// room outlines a house holds (generated rooms are convex, imported ones need not be).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "engine/math.hpp"

namespace cow {

// Twice the shoelace sum over (x, z): negative for an outline counter-clockwise seen from
// above (+Y), the house format's way round.
float signedArea2(std::span<const Vec2f> polygon);

// Even-odd rule; a point on an edge may fall either side.
bool pointInPolygon(std::span<const Vec2f> polygon, Vec2f p);

// Whether every corner turns the same way (collinear corners allowed).
bool isConvex(std::span<const Vec2f> polygon);

// Triangles (indices into the polygon) covering a simple polygon, each wound as the polygon
// is. A convex polygon gives the fan from its first corner; others are cut ear by ear. An
// outline that crosses itself gives what ears could be cut (possibly none).
std::vector<std::array<uint32_t, 3>> triangulatePolygon(std::span<const Vec2f> polygon);

}  // namespace cow

// Basic value types shared by every stage.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products, rotations
#include <array>
#include <cstdint>
#include <limits>

namespace amrg {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Three vertex indices, counter-clockwise seen from outside.
using Triangle = std::array<uint32_t, 3>;

constexpr uint32_t kInvalidIndex = std::numeric_limits<uint32_t>::max();

struct Rgb8 {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb8& o) const { return r == o.r && g == o.g && b == o.b; }
};

// A strongly typed index: NodeId and VertexId do not convert into each other.
template <typename Tag>
struct StrongId {
  uint32_t value = kInvalidIndex;
  constexpr StrongId() = default;
  constexpr explicit StrongId(uint32_t v) : value(v) {}
  constexpr bool valid() const { return value != kInvalidIndex; }
  constexpr bool operator==(StrongId o) const { return value == o.value; }
  constexpr bool operator!=(StrongId o) const { return value != o.value; }
  constexpr bool operator<(StrongId o) const { return value < o.value; }
};

}  // namespace amrg

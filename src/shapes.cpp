// Procedural test shapes. See include/amrg/shapes.h.
#include "amrg/shapes.h"

#include <cmath>
#include <map>
#include <random>

namespace amrg {

namespace {

void AddQuad(Frame& f, uint32_t a, uint32_t b, uint32_t c, uint32_t d, bool flip_diagonal) {
  if (flip_diagonal) {
    f.triangles.push_back({a, b, d});
    f.triangles.push_back({b, c, d});
  } else {
    f.triangles.push_back({a, b, c});
    f.triangles.push_back({a, c, d});
  }
}

}  // namespace

Frame MakeCube(int cells, double deformation, double jitter, uint32_t seed) {
  Frame f;
  const int m = cells;
  std::map<std::array<int, 3>, uint32_t> index;
  auto vertex = [&](int i, int j, int k) {
    auto [it, added] = index.emplace(std::array<int, 3>{i, j, k}, static_cast<uint32_t>(f.positions.size()));
    if (added) f.positions.emplace_back(double(i) / m - 0.5, double(j) / m - 0.5, double(k) / m - 0.5);
    return it->second;
  };
  // Six faces; (axis, side) with u, v spanning the face, oriented outward.
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      const int u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
      for (int a = 0; a < m; ++a) {
        for (int b = 0; b < m; ++b) {
          auto at = [&](int du, int dv) {
            std::array<int, 3> c{};
            c[axis] = side * m;
            c[u_axis] = a + du;
            c[v_axis] = b + dv;
            return vertex(c[0], c[1], c[2]);
          };
          const uint32_t p00 = at(0, 0), p10 = at(1, 0), p11 = at(1, 1), p01 = at(0, 1);
          const bool flip = ((a + b) & 1) != 0;
          if (side == 1) AddQuad(f, p00, p10, p11, p01, flip);
          else AddQuad(f, p00, p01, p11, p10, !flip);
        }
      }
    }
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const double h = 1.0 / m;
  for (auto& [key, v] : index) {
    Vec3& p = f.positions[v];
    Vec3 q = p;
    // Move only within the face plane(s) the vertex lies on, so faces stay flat-ish.
    for (int c = 0; c < 3; ++c) {
      const bool on_face = key[c] == 0 || key[c] == m;
      if (!on_face) q[c] += jitter * h * unit(rng);
    }
    q += deformation * Vec3(std::sin(2.1 * p.y() + 0.3), std::sin(1.7 * p.z() + 0.5), std::sin(1.3 * p.x() + 0.7));
    p = q;
  }
  return f;
}

Frame MakeCylinder(double radius, double length, int around, int along) {
  Frame f;
  // Caps: concentric rings spaced like the side's segments.
  const int cap_rings = std::max(2, static_cast<int>(std::lround(around / (2 * M_PI))));
  std::vector<std::pair<double, double>> all;  // (z, r) of each ring, bottom to top
  for (int i = 1; i < cap_rings; ++i) all.emplace_back(-length / 2, radius * i / cap_rings);
  for (int i = 0; i <= along; ++i) all.emplace_back(-length / 2 + length * i / along, radius);
  for (int i = cap_rings - 1; i >= 1; --i) all.emplace_back(length / 2, radius * i / cap_rings);
  const uint32_t bottom = 0;
  f.positions.emplace_back(0, 0, -length / 2);
  for (auto [z, r] : all)
    for (int a = 0; a < around; ++a) {
      const double phi = 2 * M_PI * a / around;
      f.positions.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
    }
  const uint32_t top = static_cast<uint32_t>(f.positions.size());
  f.positions.emplace_back(0, 0, length / 2);
  auto ring = [&](size_t i, int a) { return static_cast<uint32_t>(1 + i * around + (a % around)); };
  for (int a = 0; a < around; ++a) f.triangles.push_back({bottom, ring(0, a + 1), ring(0, a)});
  for (size_t i = 0; i + 1 < all.size(); ++i)
    for (int a = 0; a < around; ++a)
      AddQuad(f, ring(i, a), ring(i, a + 1), ring(i + 1, a + 1), ring(i + 1, a), ((i + a) & 1) != 0);
  const size_t last = all.size() - 1;
  for (int a = 0; a < around; ++a) f.triangles.push_back({top, ring(last, a), ring(last, a + 1)});
  return f;
}

Frame MakeIcosphere(int subdivisions) {
  Frame f;
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  const double raw[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                             {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : raw) f.positions.push_back(Vec3(p[0], p[1], p[2]).normalized());
  f.triangles = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto [it, added] = mid.emplace(key, static_cast<uint32_t>(f.positions.size()));
      if (added) f.positions.push_back((f.positions[a] + f.positions[b]).normalized());
      return it->second;
    };
    std::vector<Triangle> next;
    for (const Triangle& tri : f.triangles) {
      const uint32_t ab = midpoint(tri[0], tri[1]), bc = midpoint(tri[1], tri[2]), ca = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], ab, ca});
      next.push_back({tri[1], bc, ab});
      next.push_back({tri[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    f.triangles.swap(next);
  }
  return f;
}

Frame MakeStarFigure(int subdivisions) {
  Frame f = MakeIcosphere(subdivisions);
  struct Limb { Vec3 direction; double length; };
  const Limb limbs[] = {
      {Vec3(0, 1, 0), 1.2},                          // head
      {Vec3(1, 0.35, 0).normalized(), 2.2},          // right arm
      {Vec3(-1, 0.3, 0.05).normalized(), 2.0},       // left arm (not a mirror
      {Vec3(0.35, -1, 0.05).normalized(), 2.6},      //   image: no exact ties)
      {Vec3(-0.3, -1, -0.05).normalized(), 2.45},    // left leg
  };
  const double cos_outer = std::cos(0.42), cos_inner = std::cos(0.12);
  for (Vec3& p : f.positions) {
    double r = 1.0;
    for (const Limb& limb : limbs) {
      const double c = p.dot(limb.direction);
      if (c <= cos_outer) continue;
      const double s = std::min(1.0, (c - cos_outer) / (cos_inner - cos_outer));
      r += limb.length * s * s * (3 - 2 * s);
    }
    p *= r;
  }
  return f;
}

void TransformPositions(Frame& frame, const Mat3& rotation, const Vec3& translation, double scale) {
  for (Vec3& p : frame.positions) p = scale * (rotation * p) + translation;
}

}  // namespace amrg

// Point-to-surface distance (a bounding volume hierarchy of triangles). See
// include/amrg/surface_distance.h.
#include "amrg/surface_distance.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <limits>
#include <numeric>
#include <string>

namespace amrg {

Status CheckTriangleMesh(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                         const char* what) {
  for (size_t v = 0; v < positions.size(); ++v)
    if (!positions[v].allFinite())
      return InvalidData(std::string(what) + ": vertex " + std::to_string(v) + " is not finite");
  for (size_t f = 0; f < triangles.size(); ++f)
    for (uint32_t i : triangles[f])
      if (i >= positions.size())
        return InvalidData(std::string(what) + ": triangle " + std::to_string(f) + " names vertex " +
                           std::to_string(i) + " of " + std::to_string(positions.size()));
  return Status::Ok();
}

bool HasZeroArea(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double longest = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return !((b - a).cross(c - a).norm() > 1e-12 * longest);
}

Vec3 ClosestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Voronoi regions of the triangle's vertices, edges and face, in turn.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + (vb * denom) * ab + (vc * denom) * ac;
}

namespace {

// Squared distance from p to the box [lo, hi] (0 inside). At most one of
// the two gaps of an axis is positive.
inline double BoxSquaredDistance(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  const double dx = std::max(lo.x() - p.x(), 0.0) + std::max(p.x() - hi.x(), 0.0);
  const double dy = std::max(lo.y() - p.y(), 0.0) + std::max(p.y() - hi.y(), 0.0);
  const double dz = std::max(lo.z() - p.z(), 0.0) + std::max(p.z() - hi.z(), 0.0);
  return dx * dx + dy * dy + dz * dz;
}

// Deeper than this the tree cannot be: each split halves its triangles
// (median), and a mesh has fewer than 2^32 of them.
constexpr size_t kMaxDepth = 64;

}  // namespace

StatusOr<SurfaceDistance> SurfaceDistance::Build(const std::vector<Vec3>& positions,
                                                 const std::vector<Triangle>& triangles) {
  AMRG_RETURN_IF_ERROR(CheckTriangleMesh(positions, triangles, "mesh"));
  std::vector<uint32_t> kept;
  kept.reserve(triangles.size());
  for (size_t f = 0; f < triangles.size(); ++f) {
    const Triangle& t = triangles[f];
    if (!HasZeroArea(positions[t[0]], positions[t[1]], positions[t[2]])) kept.push_back(static_cast<uint32_t>(f));
  }
  if (kept.empty()) return InvalidData("mesh has no triangle with non-zero area");

  SurfaceDistance s;
  const size_t n = kept.size();
  std::vector<Vec3> centroid(n), lo(n), hi(n);
  for (size_t i = 0; i < n; ++i) {
    const Triangle& t = triangles[kept[i]];
    const Vec3 &a = positions[t[0]], &b = positions[t[1]], &c = positions[t[2]];
    centroid[i] = (a + b + c) / 3.0;
    lo[i] = a.cwiseMin(b).cwiseMin(c);
    hi[i] = a.cwiseMax(b).cwiseMax(c);
  }
  // Depth first: a node's first child follows it; the second's index is
  // known once the first subtree is complete. The median split keeps the
  // depth at log2 of the triangle count, so the recursion is shallow.
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  s.nodes_.reserve(2 * (n / kLeafTriangles + 1));
  auto build = [&](auto&& self, uint32_t begin, uint32_t end) -> void {
    const uint32_t node = static_cast<uint32_t>(s.nodes_.size());
    s.nodes_.emplace_back();
    Vec3 box_lo = lo[order[begin]], box_hi = hi[order[begin]];
    Vec3 c_lo = centroid[order[begin]], c_hi = c_lo;
    for (uint32_t k = begin + 1; k < end; ++k) {
      const uint32_t i = order[k];
      box_lo = box_lo.cwiseMin(lo[i]), box_hi = box_hi.cwiseMax(hi[i]);
      c_lo = c_lo.cwiseMin(centroid[i]), c_hi = c_hi.cwiseMax(centroid[i]);
    }
    s.nodes_[node].lo = box_lo;
    s.nodes_[node].hi = box_hi;
    const Vec3 extent = c_hi - c_lo;
    int axis = 0;
    if (extent.y() > extent[axis]) axis = 1;
    if (extent.z() > extent[axis]) axis = 2;
    // A leaf when small enough, or when every centroid is at one point.
    if (end - begin <= kLeafTriangles || !(extent[axis] > 0)) {
      s.nodes_[node].first = begin;
      s.nodes_[node].count = end - begin;
      return;
    }
    const uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end, [&](uint32_t x, uint32_t y) {
      return centroid[x][axis] < centroid[y][axis] || (centroid[x][axis] == centroid[y][axis] && x < y);
    });
    self(self, begin, mid);
    s.nodes_[node].first = static_cast<uint32_t>(s.nodes_.size());
    self(self, mid, end);
  };
  build(build, 0, static_cast<uint32_t>(n));
  s.corners_.resize(n);
  s.mesh_triangle_.resize(n);
  for (size_t k = 0; k < n; ++k) {
    const uint32_t f = kept[order[k]];
    const Triangle& t = triangles[f];
    s.corners_[k] = {positions[t[0]], positions[t[1]], positions[t[2]]};
    s.mesh_triangle_[k] = f;
  }
  s.slot_.assign(triangles.size(), kInvalidIndex);
  for (size_t k = 0; k < n; ++k) s.slot_[s.mesh_triangle_[k]] = static_cast<uint32_t>(k);
  return s;
}

SurfaceDistance::Closest SurfaceDistance::Search(const Vec3& p, Closest best, double squared_floor) const {
  uint32_t best_slot = best.triangle == kInvalidIndex ? kInvalidIndex : slot_[best.triangle];
  struct Entry {
    uint32_t node;
    double d2;
  };
  std::array<Entry, kMaxDepth + 1> stack;
  size_t top = 0;
  stack[top++] = {0, BoxSquaredDistance(p, nodes_[0].lo, nodes_[0].hi)};
  while (top > 0) {
    const Entry e = stack[--top];
    if (e.d2 >= best.squared_distance) continue;
    const Node& node = nodes_[e.node];
    if (node.count > 0) {
      for (uint32_t k = node.first; k < node.first + node.count; ++k) {
        const Corners& t = corners_[k];
        const Vec3 q = ClosestPointOnTriangle(p, t.a, t.b, t.c);
        const double d2 = (q - p).squaredNorm();
        if (d2 < best.squared_distance) best.point = q, best.squared_distance = d2, best_slot = k;
      }
      if (best.squared_distance <= squared_floor) break;  // within the floor: enough (QueryBeyond)
      continue;
    }
    const uint32_t near_child = e.node + 1, far_child = node.first;
    const double dn = BoxSquaredDistance(p, nodes_[near_child].lo, nodes_[near_child].hi);
    const double df = BoxSquaredDistance(p, nodes_[far_child].lo, nodes_[far_child].hi);
    // The nearer box on top, searched first.
    if (dn <= df) {
      if (df < best.squared_distance) stack[top++] = {far_child, df};
      if (dn < best.squared_distance) stack[top++] = {near_child, dn};
    } else {
      if (dn < best.squared_distance) stack[top++] = {near_child, dn};
      if (df < best.squared_distance) stack[top++] = {far_child, df};
    }
  }
  best.triangle = mesh_triangle_[best_slot];
  return best;
}

SurfaceDistance::Closest SurfaceDistance::Query(const Vec3& p) const {
  Closest none;
  none.point = p;
  none.squared_distance = std::numeric_limits<double>::infinity();
  return Search(p, none);
}

double SurfaceDistance::SquaredDistanceToTriangle(const Vec3& p, uint32_t triangle) const {
  if (triangle >= slot_.size() || slot_[triangle] == kInvalidIndex) return std::numeric_limits<double>::infinity();
  const Corners& t = corners_[slot_[triangle]];
  return (ClosestPointOnTriangle(p, t.a, t.b, t.c) - p).squaredNorm();
}

SurfaceDistance::Closest SurfaceDistance::Query(const Vec3& p, const Closest& near) const {
  return QueryBeyond(p, near, -1.0);  // no floor: always searched
}

SurfaceDistance::Closest SurfaceDistance::QueryBeyond(const Vec3& p, const Closest& near, double squared_floor) const {
  // The hint's triangle, measured from p, is the first bound.
  if (near.triangle >= slot_.size() || slot_[near.triangle] == kInvalidIndex) return Query(p);
  const Corners& t = corners_[slot_[near.triangle]];
  Closest start;
  start.point = ClosestPointOnTriangle(p, t.a, t.b, t.c);
  start.squared_distance = (start.point - p).squaredNorm();
  start.triangle = near.triangle;
  return start.squared_distance <= squared_floor ? start : Search(p, start, squared_floor);
}

double SurfaceDistance::Distance(const Vec3& p) const { return std::sqrt(Query(p).squared_distance); }

StatusOr<std::vector<double>> DistancesToSurface(const std::vector<Vec3>& points,
                                                 const std::vector<Vec3>& positions,
                                                 const std::vector<Triangle>& triangles) {
  AMRG_ASSIGN_OR_RETURN(SurfaceDistance tree, SurfaceDistance::Build(positions, triangles));
  std::vector<double> d(points.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, points.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) d[i] = tree.Distance(points[i]);
  });
  return d;
}

}  // namespace amrg

// Point-to-surface distance over one triangle mesh: the closest point of the
// surface to a query point, exact (up to rounding of the closest point on a
// triangle). Shared by the remeshed corrections (stage 6c: where each base
// vertex lands on the input's surface) and the metrics (stage 8: Hausdorff,
// RMS). Both ask hundreds of thousands of questions per frame, most of them
// near the answer before: the tree takes that answer as a bound.
#pragma once

#include <cstdint>
#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

// OK when every position is finite and every index names one of them; else
// kInvalidData naming `what` and the first fault.
Status CheckTriangleMesh(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                         const char* what);

// Whether a triangle's area is zero to rounding (|cross| <= 1e-12 · longest
// edge²): SurfaceDistance leaves such triangles out, so the metrics do too.
bool HasZeroArea(const Vec3& a, const Vec3& b, const Vec3& c);

// Exact closest point on a triangle (Voronoi regions of its vertices, edges
// and face; Ericson, Real-Time Collision Detection §5.1.5). Degenerate
// triangles give a point of one of their edges.
Vec3 ClosestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

// A bounding volume hierarchy of the mesh's triangles: boxes split at the
// median centroid along their longest side down to kLeafTriangles per leaf,
// stored depth first (a node's first child follows it). A query descends
// nearer child first and skips every box no nearer than the best triangle
// so far. Triangles whose area is zero to rounding (|cross| <= 1e-12 ·
// longest edge²) are left out: their points lie on the edges of their
// neighbours. Build once; queries are const and safe from many threads.
class SurfaceDistance {
 public:
  // Fails (kInvalidData) on non-finite positions, out-of-range indices or a
  // mesh without any triangle of non-zero area.
  static StatusOr<SurfaceDistance> Build(const std::vector<Vec3>& positions,
                                         const std::vector<Triangle>& triangles);

  struct Closest {
    Vec3 point;
    double squared_distance = 0;
    uint32_t triangle = kInvalidIndex;  // the mesh's triangle index
  };
  Closest Query(const Vec3& p) const;
  // The same closest point, found faster when `near` (an earlier answer of
  // this surface, for a query point close to p) bounds the search: its
  // triangle's distance to p is the first bound. Ties between equidistant
  // triangles may resolve to another of them.
  Closest Query(const Vec3& p, const Closest& near) const;
  // For a largest distance: the closest point where p is farther than
  // sqrt(squared_floor) from the surface; else some surface point within
  // that (`near`'s triangle's or the first found: the search stops there).
  Closest QueryBeyond(const Vec3& p, const Closest& near, double squared_floor) const;
  double Distance(const Vec3& p) const;
  // Squared distance from p to one triangle of the surface (a mesh triangle
  // index, as in Closest::triangle); infinity for one left out (zero area).
  double SquaredDistanceToTriangle(const Vec3& p, uint32_t triangle) const;

  static constexpr uint32_t kLeafTriangles = 4;

 private:
  struct Node {
    Vec3 lo, hi;
    // A leaf holds triangles [first, first + count) of corners_; an inner
    // node (count 0) has its first child next to it and its second at `first`.
    uint32_t first = 0, count = 0;
  };
  struct Corners {
    Vec3 a, b, c;
  };
  SurfaceDistance() = default;
  // Stops once the best is within sqrt(squared_floor) (never for < 0).
  Closest Search(const Vec3& p, Closest best, double squared_floor = -1.0) const;

  std::vector<Node> nodes_;
  std::vector<Corners> corners_;        // in leaf order
  std::vector<uint32_t> mesh_triangle_;  // corners_[i] is the mesh's triangle mesh_triangle_[i]
  std::vector<uint32_t> slot_;           // inverse of mesh_triangle_; kInvalidIndex where left out
};

// Exact distance of every point to the surface (parallel).
StatusOr<std::vector<double>> DistancesToSurface(const std::vector<Vec3>& points,
                                                 const std::vector<Vec3>& positions,
                                                 const std::vector<Triangle>& triangles);

}  // namespace amrg

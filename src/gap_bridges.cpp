// Stage 1c: gap bridges between pieces. See include/amrg/gap_bridges.h.
#include "amrg/gap_bridges.h"

#include <algorithm>
#include <cmath>

#include "amrg/metrics.h"
#include "point_grid.h"

namespace amrg {

std::vector<GapBridge> FindGapBridges(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                                      const std::vector<uint32_t>& piece, double gap) {
  std::vector<GapBridge> bridges;
  const size_t n = positions.size();
  if (!(gap > 0) || !std::isfinite(gap) || piece.size() != n || triangles.empty()) return bridges;

  // Vertex -> incident triangles (compressed rows); edge lengths; the
  // longest edge at each vertex (its triangles lie within that of it).
  std::vector<uint32_t> start(n + 1, 0), incident(3 * triangles.size());
  std::vector<double> edge_lengths, longest_edge(n, 0.0);
  edge_lengths.reserve(3 * triangles.size());
  uint32_t first_piece = kInvalidIndex;
  bool one_piece = true;
  for (const Triangle& t : triangles) {
    for (int c = 0; c < 3; ++c) {
      ++start[t[c] + 1];
      const double length = (positions[t[c]] - positions[t[(c + 1) % 3]]).norm();
      edge_lengths.push_back(length);
      longest_edge[t[c]] = std::max(longest_edge[t[c]], length);
      longest_edge[t[(c + 1) % 3]] = std::max(longest_edge[t[(c + 1) % 3]], length);
    }
    if (first_piece == kInvalidIndex) first_piece = piece[t[0]];
    one_piece = one_piece && piece[t[0]] == first_piece;
  }
  if (one_piece) return bridges;
  for (size_t v = 0; v < n; ++v) start[v + 1] += start[v];
  {
    std::vector<uint32_t> cursor(start.begin(), start.end() - 1);
    for (uint32_t f = 0; f < triangles.size(); ++f)
      for (uint32_t v : triangles[f]) incident[cursor[v]++] = f;
  }

  // A triangle within `gap` of a has a corner within gap + its longest edge.
  const size_t q = std::min(edge_lengths.size() - 1, edge_lengths.size() * 99 / 100);
  std::nth_element(edge_lengths.begin(), edge_lengths.begin() + static_cast<std::ptrdiff_t>(q), edge_lengths.end());
  const double reach = gap + edge_lengths[q];
  std::vector<uint32_t> used;
  for (uint32_t v = 0; v < n; ++v)
    if (start[v + 1] > start[v] && positions[v].allFinite()) used.push_back(v);
  const internal::PointGrid grid(positions, used, reach);

  struct Nearest {
    uint32_t piece;
    double distance;  // a to the piece's surface
    uint32_t corner;  // of the nearest triangle, nearest to a
    double corner_d2;
  };
  // Bounding sphere of each triangle: most candidates are rejected by it
  // before the exact distance.
  std::vector<Vec3> centre(triangles.size());
  std::vector<double> radius(triangles.size());
  for (size_t f = 0; f < triangles.size(); ++f) {
    const Triangle& t = triangles[f];
    centre[f] = (positions[t[0]] + positions[t[1]] + positions[t[2]]) / 3.0;
    radius[f] = 0;
    for (uint32_t v : t) radius[f] = std::max(radius[f], (positions[v] - centre[f]).norm());
  }
  std::vector<Nearest> nearest;
  std::vector<uint32_t> tested(triangles.size(), kInvalidIndex);  // last vertex a that tested it
  for (uint32_t a : used) {
    const Vec3& p = positions[a];
    nearest.clear();
    grid.ForEachWithin(p, reach, [&](uint32_t b, double d2) {
      if (piece[b] == piece[a]) return;
      const double near = gap + longest_edge[b];
      if (d2 > near * near) return;  // no triangle at b comes within the gap
      for (uint32_t k = start[b]; k < start[b + 1]; ++k) {
        if (tested[incident[k]] == a) continue;
        tested[incident[k]] = a;
        const double reach_f = gap + radius[incident[k]];
        if ((centre[incident[k]] - p).squaredNorm() > reach_f * reach_f) continue;
        const Triangle& t = triangles[incident[k]];
        const double d = (ClosestPointOnTriangle(p, positions[t[0]], positions[t[1]], positions[t[2]]) - p).norm();
        if (d > gap) continue;
        uint32_t corner = t[0];
        double corner_d2 = (positions[t[0]] - p).squaredNorm();
        for (int c = 1; c < 3; ++c) {
          const double c2 = (positions[t[c]] - p).squaredNorm();
          if (c2 < corner_d2 || (c2 == corner_d2 && t[c] < corner)) corner_d2 = c2, corner = t[c];
        }
        auto it = std::find_if(nearest.begin(), nearest.end(), [&](const Nearest& x) { return x.piece == piece[b]; });
        if (it == nearest.end()) {
          nearest.push_back({piece[b], d, corner, corner_d2});
        } else if (d < it->distance || (d == it->distance && corner_d2 < it->corner_d2)) {
          *it = {piece[b], d, corner, corner_d2};
        }
      }
    });
    for (const Nearest& x : nearest)
      bridges.push_back({std::min(a, x.corner), std::max(a, x.corner), std::sqrt(x.corner_d2)});
  }
  std::sort(bridges.begin(), bridges.end(),
            [](const GapBridge& l, const GapBridge& r) { return l.a != r.a ? l.a < r.a : l.b < r.b; });
  bridges.erase(std::unique(bridges.begin(), bridges.end(),
                            [](const GapBridge& l, const GapBridge& r) { return l.a == r.a && l.b == r.b; }),
                bridges.end());
  return bridges;
}

}  // namespace amrg

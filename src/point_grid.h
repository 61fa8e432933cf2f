// Internal: a uniform grid over a set of points, for radius and nearest-point
// queries (gap bridges, the node of a piece left out of the graph).
//
// Points are sorted by cell, so a cell is a contiguous run found by binary
// search: no hashing, and every query visits candidates in a fixed order
// (cells in x, y, z order, then point id), which keeps results independent
// of anything but the input.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "amrg/types.h"

namespace amrg::internal {

class PointGrid {
 public:
  // `ids` selects the points of `points` to index (kept by reference: the
  // grid must not outlive `points`). `cell` > 0.
  PointGrid(const std::vector<Vec3>& points, const std::vector<uint32_t>& ids, double cell)
      : points_(points), inv_cell_(1.0 / cell) {
    origin_ = Vec3::Constant(std::numeric_limits<double>::infinity());
    for (uint32_t id : ids)
      if (points[id].allFinite()) origin_ = origin_.cwiseMin(points[id]);
    entries_.reserve(ids.size());
    for (uint32_t id : ids) {
      const Vec3& p = points[id];
      if (!p.allFinite()) continue;
      entries_.push_back({CellOf(p), id});
    }
    std::sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      return a.cell != b.cell ? a.cell < b.cell : a.id < b.id;
    });
    if (entries_.empty()) return;
    lo_ = hi_ = entries_.front().cell;
    for (const Entry& e : entries_)
      for (int a = 0; a < 3; ++a) lo_[a] = std::min(lo_[a], e.cell[a]), hi_[a] = std::max(hi_[a], e.cell[a]);
    // A dense table of cell starts when the box has not many more cells than
    // points (a surface): O(1) per cell instead of a binary search.
    double cells = 1;
    for (int a = 0; a < 3; ++a) cells *= static_cast<double>(hi_[a] - lo_[a] + 1);
    if (cells > std::max(double(1 << 20), 16.0 * entries_.size())) return;
    dense_start_.assign(static_cast<size_t>(cells) + 1, 0);
    for (const Entry& e : entries_) ++dense_start_[DenseIndex(e.cell) + 1];
    for (size_t i = 1; i < dense_start_.size(); ++i) dense_start_[i] += dense_start_[i - 1];
  }

  bool empty() const { return entries_.empty(); }

  // Calls visit(id, squared distance) for every indexed point within
  // `radius` of q.
  template <typename Visit>
  void ForEachWithin(const Vec3& q, double radius, Visit&& visit) const {
    if (entries_.empty() || !q.allFinite()) return;
    const double r2 = radius * radius;
    const Cell c0 = CellOf(q - Vec3::Constant(radius)), c1 = CellOf(q + Vec3::Constant(radius));
    Cell c;
    for (c[0] = std::max(c0[0], lo_[0]); c[0] <= std::min(c1[0], hi_[0]); ++c[0])
      for (c[1] = std::max(c0[1], lo_[1]); c[1] <= std::min(c1[1], hi_[1]); ++c[1])
        for (c[2] = std::max(c0[2], lo_[2]); c[2] <= std::min(c1[2], hi_[2]); ++c[2])
          VisitCell(c, [&](uint32_t id) {
            const double d2 = (points_[id] - q).squaredNorm();
            if (d2 <= r2) visit(id, d2);
          });
  }

  // The indexed point nearest to q (lowest id on ties); kInvalidIndex when
  // the grid is empty. Searches shells of cells outward until no closer
  // point can remain.
  uint32_t Nearest(const Vec3& q) const {
    if (entries_.empty() || !q.allFinite()) return kInvalidIndex;
    const Cell center = CellOf(q);
    int64_t reach = 0;  // shells beyond which the grid has no cell
    for (int a = 0; a < 3; ++a)
      reach = std::max({reach, std::abs(center[a] - lo_[a]), std::abs(hi_[a] - center[a])});
    uint32_t best = kInvalidIndex;
    double best_d2 = std::numeric_limits<double>::infinity();
    for (int64_t shell = 0; shell <= reach; ++shell) {
      // Every point in shell s is at least (s - 1) cells away (less a
      // millionth of a cell for the rounding of the cells' bounds, so that
      // the answer is a full scan's, ties included).
      const double floor_distance = (static_cast<double>(shell - 1) - 1e-6) / inv_cell_;
      if (best != kInvalidIndex && shell > 0 && floor_distance * floor_distance > best_d2) break;
      // A shell of more cells than there are points (far debris, a
      // degenerate cell size): compare all points instead, same answer.
      if (24.0 * static_cast<double>(shell) * static_cast<double>(shell) > static_cast<double>(entries_.size())) {
        for (const Entry& e : entries_) {
          const double d2 = (points_[e.id] - q).squaredNorm();
          if (d2 < best_d2 || (d2 == best_d2 && e.id < best)) best_d2 = d2, best = e.id;
        }
        return best;
      }
      Cell c;
      for (c[0] = center[0] - shell; c[0] <= center[0] + shell; ++c[0])
        for (c[1] = center[1] - shell; c[1] <= center[1] + shell; ++c[1])
          for (c[2] = center[2] - shell; c[2] <= center[2] + shell; ++c[2]) {
            const bool on_shell = std::abs(c[0] - center[0]) == shell || std::abs(c[1] - center[1]) == shell ||
                                  std::abs(c[2] - center[2]) == shell;
            if (!on_shell) continue;
            VisitCell(c, [&](uint32_t id) {
              const double d2 = (points_[id] - q).squaredNorm();
              if (d2 < best_d2 || (d2 == best_d2 && id < best)) best_d2 = d2, best = id;
            });
          }
    }
    return best;
  }

 private:
  using Cell = std::array<int64_t, 3>;
  struct Entry {
    Cell cell;
    uint32_t id;
  };

  // Clamped, so that hostile coordinates or a vanishing cell size cannot
  // overflow the integer cell (points then share cells: slower, still exact).
  Cell CellOf(const Vec3& p) const {
    Cell c;
    for (int a = 0; a < 3; ++a) {
      const double x = std::floor((p[a] - origin_[a]) * inv_cell_);
      c[a] = static_cast<int64_t>(std::isfinite(x) ? std::clamp(x, -kMaxCell, kMaxCell) : kMaxCell);
    }
    return c;
  }
  static constexpr double kMaxCell = 1e15;

  // Cells in x, y, z order: the order entries_ is sorted in.
  size_t DenseIndex(const Cell& c) const {
    return (static_cast<size_t>(c[0] - lo_[0]) * static_cast<size_t>(hi_[1] - lo_[1] + 1) +
            static_cast<size_t>(c[1] - lo_[1])) * static_cast<size_t>(hi_[2] - lo_[2] + 1) +
           static_cast<size_t>(c[2] - lo_[2]);
  }

  template <typename Visit>
  void VisitCell(const Cell& c, Visit&& visit) const {
    if (!dense_start_.empty()) {
      for (int a = 0; a < 3; ++a)
        if (c[a] < lo_[a] || c[a] > hi_[a]) return;
      const size_t i = DenseIndex(c);
      for (uint32_t k = dense_start_[i]; k < dense_start_[i + 1]; ++k) visit(entries_[k].id);
      return;
    }
    auto it = std::lower_bound(entries_.begin(), entries_.end(), c,
                               [](const Entry& e, const Cell& key) { return e.cell < key; });
    for (; it != entries_.end() && it->cell == c; ++it) visit(it->id);
  }

  const std::vector<Vec3>& points_;
  double inv_cell_;
  Vec3 origin_;
  std::vector<Entry> entries_;
  Cell lo_{}, hi_{};
  std::vector<uint32_t> dense_start_;  // #cells + 1, or empty
};

}  // namespace amrg::internal

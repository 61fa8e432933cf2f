// A hash grid of points in cubic cells of one side: the points of a cell by
// its integer coordinates. For neighbour searches whose radius is known in
// advance (a match within a quantisation step, the nearest original vertex
// of a decoded one), where a tree would be more than is needed.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "amrg/mesh.h"

namespace amrg {

class PointGrid {
 public:
  using Cell = std::array<int64_t, 3>;
  explicit PointGrid(double side) : side_(side) {}
  double side() const { return side_; }
  Cell CellOf(const Vec3& p) const {
    return {static_cast<int64_t>(std::floor(p.x() / side_)), static_cast<int64_t>(std::floor(p.y() / side_)),
            static_cast<int64_t>(std::floor(p.z() / side_))};
  }
  void Insert(uint32_t id, const Vec3& p) { cells_[CellOf(p)].push_back(id); }
  // The ids inserted into cell c, in insertion order (none: empty).
  const std::vector<uint32_t>& Points(const Cell& c) const {
    const auto it = cells_.find(c);
    return it == cells_.end() ? none_ : it->second;
  }

 private:
  struct Hash {
    size_t operator()(const Cell& k) const {
      return static_cast<size_t>(k[0] * 73856093 ^ k[1] * 19349663 ^ k[2] * 83492791);
    }
  };
  double side_;
  std::unordered_map<Cell, std::vector<uint32_t>, Hash> cells_;
  std::vector<uint32_t> none_;
};

}  // namespace amrg

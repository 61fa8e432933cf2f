#include "amrg/mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace amrg {

double BoundingBoxDiagonal(const std::vector<Vec3>& positions) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = -lo;
  bool any = false;
  for (const Vec3& p : positions) {
    if (!p.allFinite()) continue;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    any = true;
  }
  if (!any) return 0.0;
  const double d = (hi - lo).norm();
  return std::isfinite(d) ? d : std::numeric_limits<double>::max();
}

std::vector<std::vector<uint32_t>> CoincidentVertexGroups(const std::vector<Vec3>& positions) {
  std::vector<uint32_t> order(positions.size());
  std::iota(order.begin(), order.end(), 0u);
  auto less = [&](uint32_t a, uint32_t b) {
    const Vec3& p = positions[a];
    const Vec3& q = positions[b];
    if (p.x() != q.x()) return p.x() < q.x();
    if (p.y() != q.y()) return p.y() < q.y();
    if (p.z() != q.z()) return p.z() < q.z();
    return a < b;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<std::vector<uint32_t>> groups;
  for (size_t i = 0; i < order.size();) {
    size_t j = i + 1;
    while (j < order.size() && positions[order[j]] == positions[order[i]]) ++j;
    if (j - i >= 2) groups.emplace_back(order.begin() + i, order.begin() + j);
    i = j;
  }
  std::sort(groups.begin(), groups.end(),
            [](const std::vector<uint32_t>& a, const std::vector<uint32_t>& b) { return a[0] < b[0]; });
  return groups;
}

}  // namespace amrg

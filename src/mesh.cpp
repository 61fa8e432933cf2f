#include "amrg/mesh.h"

#include <cmath>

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

}  // namespace amrg

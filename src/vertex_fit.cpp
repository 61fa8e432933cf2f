// Stage 5b: consistent connectivity, node motion fitted to the vertices.
// See include/amrg/vertex_fit.h.
#include "amrg/vertex_fit.h"

#include <Eigen/SVD>
#include <cmath>
#include <string>

namespace amrg {

bool SameConnectivity(const Frame& base, const Frame& frame) {
  return frame.positions.size() == base.positions.size() && frame.triangles == base.triangles &&
         frame.uv_triangles == base.uv_triangles && frame.uvs == base.uvs;
}

namespace {

// The rotation R maximising tr(R·H) (H = Σ a·bᵀ of base vectors a and frame
// vectors b), i.e. the least-squares rotation taking the a's onto the b's.
Mat3 BestRotation(const Mat3& H) {
  Eigen::JacobiSVD<Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3 U = svd.matrixU(), V = svd.matrixV();
  Mat3 D = Mat3::Identity();
  if ((V * U.transpose()).determinant() < 0) D(2, 2) = -1;
  return V * D * U.transpose();
}

bool Finite(const Vec3& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

}  // namespace

StatusOr<VertexMotionFitter> VertexMotionFitter::Create(const std::vector<Vec3>& base, const SkinBinding& binding,
                                                        const std::vector<Vec3>& region_centres,
                                                        const VertexFitOptions& options) {
  const size_t n = region_centres.size();
  if (binding.vertices.size() != base.size())
    return InvalidArgument("vertex fit: binding of " + std::to_string(binding.vertices.size()) + " vertices for " +
                           std::to_string(base.size()));
  if (n == 0) return InvalidArgument("vertex fit: no nodes");
  VertexMotionFitter f;
  f.options_ = options;
  f.base_ = base;
  f.influences_.resize(base.size());
  f.members_.resize(n);
  for (size_t v = 0; v < base.size(); ++v) {
    double total = 0;
    for (const SkinInfluence& in : binding.vertices[v]) {
      if (in.weight == 0) continue;
      if (in.node >= n)
        return InvalidArgument("vertex fit: vertex " + std::to_string(v) + " names node " + std::to_string(in.node) +
                               " of " + std::to_string(n));
      total += in.weight;
    }
    if (total <= 0) continue;
    for (const SkinInfluence& in : binding.vertices[v]) {
      if (in.weight == 0) continue;
      const double w = in.weight / total;  // as ReconstructSkin normalises
      f.influences_[v].push_back({in.node, w});
      f.members_[in.node].emplace_back(static_cast<uint32_t>(v), w);
    }
  }
  f.base_positions_ = region_centres;
  f.spread_.assign(n, 0.0);
  for (size_t k = 0; k < n; ++k) {
    double total = 0;
    Vec3 c = Vec3::Zero();
    for (const auto& [v, w] : f.members_[k]) c += w * base[v], total += w;
    if (total <= 0) continue;
    c /= total;
    f.base_positions_[k] = c;
    for (const auto& [v, w] : f.members_[k]) f.spread_[k] += w * (base[v] - c).squaredNorm();
  }
  f.previous_rotation_.assign(n, Mat3::Identity());
  return f;
}

StatusOr<std::vector<NodeMotion>> VertexMotionFitter::Fit(const std::vector<Vec3>& y) {
  if (y.size() != base_.size())
    return InvalidArgument("vertex fit: frame of " + std::to_string(y.size()) + " vertices for a base of " +
                           std::to_string(base_.size()));
  const size_t n = base_positions_.size();
  std::vector<uint8_t> usable(y.size());
  for (size_t v = 0; v < y.size(); ++v) usable[v] = Finite(y[v]);

  // Transforms x ↦ R_k (x − c_k) + t_k.
  std::vector<Mat3> R(n, Mat3::Identity());
  std::vector<Vec3> t = base_positions_;

  // 1. Each node alone, on its own vertices weighted by its skin weights.
  for (size_t k = 0; k < n; ++k) {
    const Vec3& c = base_positions_[k];
    double total = 0;
    Vec3 mean = Vec3::Zero();
    for (const auto& [v, w] : members_[k])
      if (usable[v]) mean += w * y[v], total += w;
    if (total <= 0) {  // no vertex to follow: keep the previous rotation, stay put
      R[k] = previous_rotation_[k];
      continue;
    }
    mean /= total;
    Mat3 H = Mat3::Zero();
    for (const auto& [v, w] : members_[k])
      if (usable[v]) H += w * (base_[v] - c) * (y[v] - mean).transpose();
    H += options_.temporal_bias * spread_[k] * previous_rotation_[k].transpose();
    R[k] = BestRotation(H);
    t[k] = mean;
  }

  // 2. The blend: block Gauss–Seidel on Σ_v |Σ_j w_vj T_j(x_v) − y_v|².
  if (options_.sweeps > 0) {
    std::vector<Vec3> blend(y.size(), Vec3::Zero());
    for (size_t v = 0; v < y.size(); ++v)
      for (const Influence& in : influences_[v]) blend[v] += in.weight * (R[in.node] * (base_[v] - base_positions_[in.node]) + t[in.node]);
    std::vector<Vec3> rest;  // r_v of node k's members, in members_[k]'s order
    for (int sweep = 0; sweep < options_.sweeps; ++sweep) {
      for (size_t k = 0; k < n; ++k) {
        const Vec3& c = base_positions_[k];
        // Node k's transform T minimises Σ_v |w_v T(x_v) − r_v|², r_v = what
        // the other nodes leave of y_v: weights w², targets r_v / w_v.
        double a_total = 0;
        Vec3 x_mean = Vec3::Zero(), z_mean = Vec3::Zero();
        rest.resize(members_[k].size());
        for (size_t i = 0; i < members_[k].size(); ++i) {
          const auto& [v, w] = members_[k][i];
          if (!usable[v]) continue;
          const Vec3 own = w * (R[k] * (base_[v] - c) + t[k]);
          rest[i] = y[v] - (blend[v] - own);
          x_mean += w * w * base_[v];
          z_mean += w * rest[i];
          a_total += w * w;
        }
        if (a_total <= 0) continue;
        x_mean /= a_total;
        z_mean /= a_total;
        Mat3 H = Mat3::Zero();
        for (size_t i = 0; i < members_[k].size(); ++i) {
          const auto& [v, w] = members_[k][i];
          if (usable[v]) H += w * (base_[v] - x_mean) * rest[i].transpose();
        }
        H += options_.temporal_bias * spread_[k] * previous_rotation_[k].transpose();
        const Mat3 R_new = BestRotation(H);
        const Vec3 t_new = z_mean + R_new * (c - x_mean);  // T(x_mean) = z_mean
        for (const auto& [v, w] : members_[k])
          blend[v] += w * ((R_new - R[k]) * (base_[v] - c) + (t_new - t[k]));
        R[k] = R_new;
        t[k] = t_new;
      }
    }
  }

  std::vector<NodeMotion> out(n);
  for (size_t k = 0; k < n; ++k) {
    out[k].position = t[k];
    out[k].rotation = Eigen::Quaterniond(R[k]).normalized();
    previous_rotation_[k] = R[k];
  }
  return out;
}

}  // namespace amrg

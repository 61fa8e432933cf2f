// Export stage, part 2: corrections as glTF morph targets (see gltf_morph.h).
#include "gltf_morph.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Dense>

#include "amrg/corrections.h"
#include "amrg/reconstruct.h"

namespace amrg {
namespace {

constexpr int kBlock = 8;  // targets added per round of the range finder

// M_v = Σ_j ŵ_j R_j(t): the linear part of glTF's blended joint matrix, with
// the influences SkinPositions uses (normalised like WEIGHTS_0).
Mat3 BlendedRotation(const SkinBinding& binding, const std::vector<RigidTransform>& transforms, size_t v) {
  Mat3 m = Mat3::Zero();
  double total = 0;
  for (const SkinInfluence& in : binding.vertices[v]) {
    if (in.weight == 0 || in.node >= transforms.size()) continue;
    m += static_cast<double>(in.weight) * transforms[in.node].rotation;
    total += in.weight;
  }
  return total > 0 ? Mat3(m / total) : Mat3::Identity();
}

// Bind-space d with M d ≈ c. A blend of rotations is well conditioned unless
// its rotations nearly cancel (a vertex between two nodes turned ~180°
// apart, which a remeshed segment's pose can do); there the pseudo-inverse
// keeps d bounded (|d| ≤ 50 |c|: a target that large would swing the vertex
// between keyframes) and the caller counts what it leaves.
Vec3 SolveBlend(const Mat3& m, const Vec3& c) {
  constexpr double kSmallest = 0.02;
  if (std::fabs(m.determinant()) > kSmallest) return m.inverse() * c;  // det ≤ σ_min: all σ ≥ det
  Eigen::JacobiSVD<Mat3> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vec3 s = svd.singularValues();
  for (int i = 0; i < 3; ++i) s[i] = s[i] >= kSmallest ? 1.0 / s[i] : 0.0;
  return svd.matrixV() * s.asDiagonal() * svd.matrixU().transpose() * c;
}

// Largest per-vertex distance over every column (frame) of a 3V × T matrix.
double WorstVertex(const Eigen::MatrixXf& r) {
  double worst = 0;
  for (Eigen::Index t = 0; t < r.cols(); ++t)
    for (Eigen::Index i = 0; i + 2 < r.rows(); i += 3)
      worst = std::max(worst, static_cast<double>(r.col(t).segment<3>(i).squaredNorm()));
  return std::sqrt(worst);
}

}  // namespace

StatusOr<MorphTargets> CorrectionMorphTargets(const EncodedSegment& segment, double tolerance, size_t max_targets) {
  const Frame& base = segment.CorrectedMesh();
  const SkinBinding& binding = segment.CorrectedBinding();
  const size_t V = base.positions.size(), T = segment.frame_count;
  if (!segment.corrections) return InvalidArgument("glTF morph targets: the segment has no corrections");
  const VertexCorrections& k = *segment.corrections;
  if (k.vertex_count != V || k.frame_count != T || k.steps.size() != T || k.values.size() != V * T ||
      binding.vertices.size() != V || segment.tracks.frame_count != T)
    return InvalidData("glTF morph targets: corrections of " + std::to_string(k.vertex_count) + " vertices x " +
                       std::to_string(k.frame_count) + " frames do not fit the segment");
  MorphTargets out;
  out.vertex_count = V;
  out.frame_count = T;

  // The exact bind-space displacements, one column per frame.
  const CorrectionFrames frames = segment.correction_frames.basis.size() == V
                                      ? segment.correction_frames
                                      : ComputeCorrectionFrames(base, binding);
  Eigen::MatrixXf d = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(3 * V), static_cast<Eigen::Index>(T));
  double largest_correction = 0, solve_error = 0;
  for (size_t t = 0; t < T; ++t) {
    const std::vector<RigidTransform> transforms = NodeTransforms(segment.tracks, segment.graph, static_cast<uint32_t>(t));
    const CorrectionSteps& step = k.steps[t];
    // The world-space corrections; welded (CORW): each group's mean, as the
    // decoder puts every copy at the mean of their positions, and copies
    // share one skin position (the binding is the welded surface's).
    std::vector<Vec3> world(V, Vec3::Zero());
    for (size_t v = 0; v < V; ++v) {
      const std::array<int32_t, 3>& q = k.values[t * V + v];
      if (q[0] == 0 && q[1] == 0 && q[2] == 0) continue;
      world[v] = LocalFrame(frames, transforms, v) * Vec3(q[0] * step.tangent, q[1] * step.tangent, q[2] * step.normal);
    }
    if (segment.welded_corrections) WeldCopies(frames, world);
    for (size_t v = 0; v < V; ++v) {
      const Vec3& c = world[v];
      if (c.isZero(0.0)) continue;
      const Mat3 m = BlendedRotation(binding, transforms, v);
      const Vec3 bind = SolveBlend(m, c);
      largest_correction = std::max(largest_correction, c.norm());
      const double left = (m * bind - c).norm();
      if (left > 1e-9 * c.norm()) ++out.blend_limited;
      solve_error = std::max(solve_error, left);
      d.col(static_cast<Eigen::Index>(t)).segment<3>(static_cast<Eigen::Index>(3 * v)) = bind.cast<float>();
    }
  }
  if (max_targets == 0 || largest_correction == 0) {
    out.max_error = largest_correction;  // the pose layer alone: the whole correction is missing
    return out;
  }

  // Adaptive randomised range finder on the residual. The world-space error
  // of a bind-space residual r is |M r| ≤ |r| (M is a convex blend of
  // rotations), so bounding r bounds the drawn surface.
  const size_t cap = std::min(max_targets, T);
  std::mt19937 random(20261217u);
  auto uniform = [&random] { return static_cast<float>(random() / 4294967296.0 * 2.0 - 1.0); };
  Eigen::MatrixXf residual = d;
  Eigen::MatrixXf basis(d.rows(), 0);
  double worst = WorstVertex(residual);
  out.blend_error = solve_error;
  while (worst > tolerance && static_cast<size_t>(basis.cols()) < cap) {
    const Eigen::Index b = static_cast<Eigen::Index>(std::min<size_t>(kBlock, cap - basis.cols()));
    Eigen::MatrixXf omega(d.cols(), b);
    for (Eigen::Index j = 0; j < b; ++j)
      for (Eigen::Index i = 0; i < omega.rows(); ++i) omega(i, j) = uniform();
    Eigen::MatrixXf y = residual * omega;
    y = residual * (residual.transpose() * y).eval();  // one power iteration: sharper directions
    // Twice-projected Gram–Schmidt (float needs the second pass), dropping
    // columns that the basis already spans.
    std::vector<Eigen::VectorXf> kept;
    for (Eigen::Index j = 0; j < b; ++j) {
      Eigen::VectorXf col = y.col(j);
      const float before = col.norm();
      if (!(before > 0)) continue;
      for (int pass = 0; pass < 2; ++pass) {
        if (basis.cols()) col -= basis * (basis.transpose() * col);
        for (const Eigen::VectorXf& q : kept) col -= q.dot(col) * q;
      }
      const float after = col.norm();
      if (after > 1e-4f * before) kept.push_back(col / after);
    }
    if (kept.empty()) break;  // the residual is rounding
    Eigen::MatrixXf block(d.rows(), static_cast<Eigen::Index>(kept.size()));
    for (size_t j = 0; j < kept.size(); ++j) block.col(static_cast<Eigen::Index>(j)) = kept[j];
    residual -= block * (block.transpose() * residual);
    Eigen::MatrixXf grown(d.rows(), basis.cols() + block.cols());
    grown << basis, block;
    basis.swap(grown);
    worst = WorstVertex(residual);
  }

  // Weights: the exact projections of every frame; the error is measured on
  // what the weights actually reproduce.
  const Eigen::MatrixXf weights = basis.transpose() * d;  // K × T
  out.max_error = WorstVertex(d - basis * weights) + solve_error;
  const size_t K = static_cast<size_t>(basis.cols());
  out.targets.assign(K, std::vector<float>(3 * V));
  for (size_t j = 0; j < K; ++j)
    Eigen::Map<Eigen::VectorXf>(out.targets[j].data(), d.rows()) = basis.col(static_cast<Eigen::Index>(j));
  out.weights.resize(T * K);
  for (size_t t = 0; t < T; ++t)
    for (size_t j = 0; j < K; ++j)
      out.weights[t * K + j] = weights(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(t));
  return out;
}

}  // namespace amrg

// Stage 6b: per-vertex corrections (see include/amrg/corrections.h).
#include "amrg/corrections.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace amrg {

namespace {

// An orthonormal basis with `n` as third column; the tangents are fixed by
// the axis least aligned with n (deterministic).
Mat3 BasisAround(const Vec3& n) {
  const Vec3 a = std::fabs(n.x()) <= std::fabs(n.y()) && std::fabs(n.x()) <= std::fabs(n.z())
                     ? Vec3::UnitX()
                     : (std::fabs(n.y()) <= std::fabs(n.z()) ? Vec3::UnitY() : Vec3::UnitZ());
  const Vec3 t1 = n.cross(a).normalized();
  const Vec3 t2 = n.cross(t1);
  Mat3 b;
  b.col(0) = t1;
  b.col(1) = t2;
  b.col(2) = n;
  return b;
}

}  // namespace

std::vector<Vec3> AreaWeightedNormalSums(const Frame& mesh) {
  const size_t n = mesh.positions.size();
  std::vector<Vec3> normals(n, Vec3::Zero());
  for (const Triangle& t : mesh.triangles) {
    if (t[0] >= n || t[1] >= n || t[2] >= n) continue;
    const Vec3 area2 = (mesh.positions[t[1]] - mesh.positions[t[0]]).cross(mesh.positions[t[2]] - mesh.positions[t[0]]);
    if (!area2.allFinite()) continue;
    for (int c = 0; c < 3; ++c) normals[t[c]] += area2;
  }
  return normals;
}

CorrectionFrames ComputeCorrectionFrames(const Frame& base, const SkinBinding& binding) {
  const size_t n = base.positions.size();
  const std::vector<Vec3> normals = AreaWeightedNormalSums(base);
  CorrectionFrames frames;
  frames.basis.resize(n);
  frames.node.assign(n, kInvalidIndex);
  for (size_t v = 0; v < n; ++v) {
    const double len = normals[v].norm();
    frames.basis[v] = BasisAround(len > 0 && std::isfinite(len) ? Vec3(normals[v] / len) : Vec3::UnitZ());
    if (v >= binding.vertices.size()) continue;
    uint16_t best = 0;
    for (const SkinInfluence& in : binding.vertices[v])
      if (in.weight > best) best = in.weight, frames.node[v] = in.node;  // first of equal weights wins
  }
  const bool finite = std::all_of(base.positions.begin(), base.positions.end(),
                                  [](const Vec3& p) { return p.allFinite(); });
  if (finite) frames.coincident = CoincidentVertexGroups(base.positions);
  return frames;
}

void WeldCopies(const CorrectionFrames& frames, std::vector<Vec3>& positions) {
  for (const std::vector<uint32_t>& group : frames.coincident) {
    // The mean, summed in the group's order (the same bits on every side).
    Vec3 sum = Vec3::Zero();
    bool inside = true;
    for (uint32_t v : group) {
      if (v >= positions.size()) inside = false;
      else sum += positions[v];
    }
    if (!inside) continue;
    const Vec3 mean = sum / static_cast<double>(group.size());
    for (uint32_t v : group) positions[v] = mean;
  }
}

CorrectionSteps StepsForBound(double bound, double tangent_ratio) {
  CorrectionSteps s;
  s.normal = 2.0 * bound / std::sqrt(1.0 + 2.0 * tangent_ratio * tangent_ratio) * (1.0 - 1e-6);
  s.tangent = s.normal * tangent_ratio;
  return s;
}

double BoundOfSteps(const CorrectionSteps& steps) {
  return 0.5 * std::sqrt(steps.normal * steps.normal + 2.0 * steps.tangent * steps.tangent);
}

Mat3 LocalFrame(const CorrectionFrames& frames, const std::vector<RigidTransform>& transforms, size_t v) {
  const uint32_t j = frames.node[v];
  return j < transforms.size() ? Mat3(transforms[j].rotation * frames.basis[v]) : frames.basis[v];
}

std::vector<std::array<double, 3>> LocalResiduals(const std::vector<Vec3>& posed, const std::vector<Vec3>& target,
                                                  const CorrectionFrames& frames,
                                                  const std::vector<RigidTransform>& transforms,
                                                  const CorrectionSteps& steps) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::array<double, 3>> out(posed.size(), {nan, nan, nan});
  const double step[3] = {steps.tangent, steps.tangent, steps.normal};
  for (size_t v = 0; v < posed.size() && v < target.size(); ++v) {
    const Vec3 r = target[v] - posed[v];
    if (!r.allFinite()) continue;
    const Vec3 local = LocalFrame(frames, transforms, v).transpose() * r;
    for (int c = 0; c < 3; ++c) out[v][c] = local[c] / step[c];
  }
  return out;
}

void ApplyCorrections(const std::array<int32_t, 3>* values, const CorrectionFrames& frames,
                      const std::vector<RigidTransform>& transforms, const CorrectionSteps& steps,
                      std::vector<Vec3>& positions) {
  for (size_t v = 0; v < positions.size(); ++v) {
    const std::array<int32_t, 3>& q = values[v];
    if (q[0] == 0 && q[1] == 0 && q[2] == 0) continue;
    const Vec3 local(q[0] * steps.tangent, q[1] * steps.tangent, q[2] * steps.normal);
    positions[v] += LocalFrame(frames, transforms, v) * local;
  }
}

Status ReconstructCorrected(const EncodedSegment& segment, const CorrectionFrames& frames, uint32_t frame,
                            std::vector<Vec3>& positions) {
  if (!segment.corrections) return Reconstruct(segment, frame, ReconstructMethod::kSkin, positions);
  const Frame& base = segment.CorrectedMesh();
  const SkinBinding& binding = segment.CorrectedBinding();
  if (frame >= segment.tracks.frame_count)
    return InvalidArgument("frame " + std::to_string(frame) + " is outside the segment's " +
                           std::to_string(segment.tracks.frame_count) + " frames");
  if (binding.vertices.size() != base.positions.size())
    return InvalidData("segment has no skin binding for its " + std::to_string(base.positions.size()) +
                       " base vertices");
  const VertexCorrections& k = *segment.corrections;
  if (k.vertex_count != base.positions.size() || frame >= k.frame_count || k.steps.size() != k.frame_count ||
      frames.basis.size() != base.positions.size())
    return InvalidData("corrections of " + std::to_string(k.vertex_count) + " vertices x " +
                       std::to_string(k.frame_count) + " frames do not fit the segment");
  const std::vector<RigidTransform> transforms = NodeTransforms(segment.tracks, segment.graph, frame);
  SkinPositions(base.positions, binding, transforms, positions);
  ApplyCorrections(&k.values[size_t{frame} * k.vertex_count], frames, transforms, k.steps[frame],
                   positions);
  if (segment.welded_corrections) WeldCopies(frames, positions);
  return Status::Ok();
}

}  // namespace amrg

// Stage 6 (baseline): the paper's §4.2 graph-driven submesh deformation,
// kept as the reference every improvement is measured against.
#include <string>

#include "amrg/reconstruct.h"

namespace amrg {

namespace {

// The smallest rotation taking direction `u` onto direction `v`.
Mat3 AligningRotation(const Vec3& u, const Vec3& v) {
  if (u.norm() <= 0 || v.norm() <= 0) return Mat3::Identity();
  return Eigen::Quaterniond::FromTwoVectors(u, v).toRotationMatrix();
}

}  // namespace

Status ReconstructPaper(const EncodedSegment& segment, uint32_t frame, std::vector<Vec3>& positions) {
  const Frame& base = segment.base_mesh.mesh;
  const NodeTracks& tracks = segment.tracks;
  const GraphDescription& graph = segment.graph;
  if (graph.vertex_node.size() != base.positions.size())
    return InvalidData("segment stores no node of each base vertex (needed by --method paper)");
  // Per node N_i: T = mean displacement of its lower neighbours N_{i-1}
  // (eq. 2); then a rotation about their new mean N̄' taking A = N_i + T to
  // the tracked N_i'. A node with no lower neighbour only translates.
  std::vector<RigidTransform> moves(tracks.node_count);
  for (uint32_t k = 0; k < tracks.node_count; ++k) {
    const Vec3 p0 = tracks.position(0, k), p1 = tracks.position(frame, k);
    RigidTransform& m = moves[k];
    const auto& lower = graph.nodes[k].lower_neighbors;
    Vec3 mean0 = Vec3::Zero(), mean1 = Vec3::Zero();
    int count = 0;
    for (uint32_t j : lower) {
      if (j >= tracks.node_count) continue;
      mean0 += tracks.position(0, j);
      mean1 += tracks.position(frame, j);
      ++count;
    }
    if (count == 0) {
      m.from = p0, m.to = p1;  // x + (p1 - p0)
      continue;
    }
    mean0 /= count, mean1 /= count;
    const Vec3 translation = mean1 - mean0;
    const Vec3 a = p0 + translation;
    // x' = R (x + T − N̄') + N̄'  ==  R (x − (N̄' − T)) + N̄'
    m.rotation = AligningRotation(a - mean1, p1 - mean1);
    m.from = mean1 - translation;
    m.to = mean1;
  }
  positions.resize(base.positions.size());
  for (size_t v = 0; v < base.positions.size(); ++v) {
    const uint32_t k = graph.vertex_node[v];
    positions[v] = k < moves.size() ? moves[k].Apply(base.positions[v]) : base.positions[v];
  }
  return Status::Ok();
}

}  // namespace amrg

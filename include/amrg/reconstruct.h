// Stage 6: rebuilding a frame from the base mesh and the node tracks.
//
// Two methods (DESIGN stage 6):
// - kPaper, the paper's §4.2 baseline, kept forever: each node's submesh is
//   translated by the mean displacement of its lower-μ neighbours, then
//   rotated about their new mean position by the angle that brings the
//   translated node onto its tracked position. Submeshes move independently,
//   so cracks open at region borders.
// - kSkin (default), linear blend skinning: every base vertex follows a
//   weighted blend of node rigid transforms, x' = Σ_j w_j (R_j (x − p_j(0)) +
//   p_j(t)). Weights are smooth over the surface (one-hot node membership
//   diffused along the welded mesh, four largest kept), so no crack can open:
//   coincident points have one welded vertex and one weight vector.
//
// Node rotations R_j(t) are the tracker's, when the segment stores them;
// otherwise they are derived from the node positions, identically at encode
// and decode (see NodeTransforms).
#pragma once

#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

enum class ReconstructMethod { kSkin, kPaper };

struct RigidTransform {
  Mat3 rotation = Mat3::Identity();
  Vec3 from = Vec3::Zero();  // the node's base-frame position p(0)
  Vec3 to = Vec3::Zero();    // the node's position p(t)
  Vec3 Apply(const Vec3& x) const { return rotation * (x - from) + to; }
};

// Full (symmetric) neighbour lists of the stored graph's nodes.
std::vector<std::vector<uint32_t>> NodeNeighbors(const GraphDescription& graph);

// Per-node rigid transforms from the base frame (segment frame 0) to segment
// frame t. Stored rotations are used as they are. Otherwise the rotation of node k is the best rotation (Kabsch, weighted by
// 1/|a|) taking the vectors from k to the nodes within three graph hops in frame 0 onto the same vectors in frame t; a small bias
// toward the identity resolves the twist that collinear neighbours (a limb)
// leave undetermined. Deterministic.
std::vector<RigidTransform> NodeTransforms(const NodeTracks& tracks, const GraphDescription& graph,
                                           uint32_t frame);

struct SkinOptions {
  // Weights are diffused over σ = spread × (typical node size), the node
  // size being sqrt(surface area / node count).
  double spread = 0.5;
  int max_steps = 400;
  // Weights also diffuse across the gap bridges between pieces closer than
  // bridge_gap x diagonal (gap_bridges.h), so that two pieces of a seam get
  // the same blend and no crack opens between them. 0 (what the decoder
  // derives a binding with): within pieces only. The encoder binds a
  // consistent-connectivity segment whose base mesh has bridges with
  // kDefaultBridgeGap and stores that binding (SKIN).
  double bridge_gap = 0;
};

// Skin weights for the canonical base mesh from the finest-level node of each
// base vertex (vertex_node, kInvalidIndex for vertices outside the graph:
// they take the weights of the nearest graph vertex).
StatusOr<SkinBinding> ComputeSkinBinding(const Frame& base, const std::vector<uint32_t>& vertex_node,
                                         uint32_t node_count, const SkinOptions& options = {});

// The blend of kSkin: x' = Σ_j w_j T_j(x) / Σ_j w_j per base vertex (a vertex
// without influences stays where it is).
void SkinPositions(const std::vector<Vec3>& base, const SkinBinding& binding,
                   const std::vector<RigidTransform>& transforms, std::vector<Vec3>& positions);

// Whether `base` has pieces that gap bridges join at `bridge_gap` x its
// diagonal (then a binding with that gap differs from one without).
StatusOr<bool> HasGapBridges(const Frame& base, double bridge_gap);

// The two methods directly (Reconstruct dispatches to them).
Status ReconstructSkin(const EncodedSegment& segment, uint32_t frame, std::vector<Vec3>& positions);
Status ReconstructPaper(const EncodedSegment& segment, uint32_t frame, std::vector<Vec3>& positions);

// Positions of segment frame `frame`, #V = base.positions.size().
Status Reconstruct(const EncodedSegment& segment, uint32_t frame, ReconstructMethod method,
                   std::vector<Vec3>& positions);

}  // namespace amrg

// Stage 5b: consistent connectivity (DESIGN 6b). When every frame of a
// segment has the base frame's vertices and faces (an exported animation),
// vertex i is the same point of the body in every frame: node motion is
// fitted to the vertices themselves instead of being searched for (no
// matching, no registration, no drift), and μ and the graph are needed on the
// segment's base frame only.
//
// The fit targets what the decoder rebuilds: linear blend skinning of the
// base mesh with the segment's skin binding (reconstruct.h). Per frame it
// first fits every node's rigid transform to its own vertices (weighted by
// the node's skin weights, Kabsch), then refines all of them together, a few
// block Gauss–Seidel sweeps on Σ_v |Σ_j w_vj T_j(x_v) − y_v|² (each node's
// rigid transform is the exact minimiser with the others held fixed), so the
// blend itself, not each node alone, is what comes close to the frame.
#pragma once

#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/mesh.h"
#include "amrg/status.h"
#include "amrg/types.h"

namespace amrg {

// True when `frame` has `base`'s vertex count, exactly its triangle list (the
// same vertex indices per face, in order) and the same texture coordinates
// per corner (UV values and UV indices). Positions may differ.
bool SameConnectivity(const Frame& base, const Frame& frame);

struct VertexFitOptions {
  int sweeps = 4;  // refinement sweeps over all nodes after the per-node fits (0 = per-node fits only)
  // Pull of each node's rotation toward its previous frame's, relative to the
  // node's own spread (Σ w·|x − c|²): decides the twist a flat or thin node
  // leaves undetermined and keeps rotations smooth in time, without moving
  // what the vertices decide.
  double temporal_bias = 1e-4;
};

// One node's rigid motion from the base frame to a frame:
// x' = rotation · (x − base_position) + position.
struct NodeMotion {
  Vec3 position = Vec3::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};

class VertexMotionFitter {
 public:
  // `base`: the canonical base positions (the decoder's rest pose); `binding`:
  // the segment's skin binding of those vertices (weights of
  // region_centres.size() nodes, as ComputeSkinBinding gives it);
  // `region_centres`: each node's region barycentre, the base position of a
  // node no vertex weighs. InvalidArgument on mismatched sizes or a node
  // index out of range.
  static StatusOr<VertexMotionFitter> Create(const std::vector<Vec3>& base, const SkinBinding& binding,
                                             const std::vector<Vec3>& region_centres,
                                             const VertexFitOptions& options = {});

  // Node positions in the base frame: each node's skin-weighted barycentre
  // (the position every motion is relative to, NodeMotion of frame 0).
  const std::vector<Vec3>& base_positions() const { return base_positions_; }

  // The motion of every node that takes `base` closest to `frame_positions`
  // (same vertex count, same order). Non-finite frame positions are ignored.
  // Frames should come in order: each fit starts from the previous one.
  StatusOr<std::vector<NodeMotion>> Fit(const std::vector<Vec3>& frame_positions);

 private:
  VertexMotionFitter() = default;
  struct Influence {
    uint32_t node;
    double weight;  // normalised: a vertex's weights sum to 1
  };
  std::vector<Vec3> base_;
  std::vector<std::vector<Influence>> influences_;        // per vertex
  std::vector<std::vector<std::pair<uint32_t, double>>> members_;  // per node: (vertex, weight)
  std::vector<Vec3> base_positions_;
  std::vector<double> spread_;                           // per node Σ w |x − c|²
  std::vector<Mat3> previous_rotation_;
  VertexFitOptions options_;
};

}  // namespace amrg

// Export stage, part 2: a segment's per-frame corrections (stage 6b) as
// glTF morph targets.
//
// glTF applies morph targets before skinning, in the bind pose:
//   x'(t) = Σ_j w_j J_j(t) (x + Σ_k a_k(t) D_k)  =  skin(x, t) + M_v(t) Σ_k a_k(t) D_k(v),
// with M_v(t) = Σ_j w_j R_j(t), the blend of the joints' rotations. The
// decoder adds c_v(t) = L_v(t) q_v(t) (corrections.h) after skinning, so the
// bind-pose displacement that reproduces frame t exactly is
// d_v(t) = M_v(t)⁻¹ c_v(t). One target per frame would be exact but costs
// 12 bytes × vertices × frames; the frames' displacements are strongly
// correlated (a fold that persists, a bulge that grows), so the targets are
// an orthonormal basis of their span found by an adaptive randomised range
// finder (Halko, Martinsson, Tropp 2011, §4.4 with one power iteration),
// grown block by block until every vertex of every frame is within the
// tolerance, and the weights a_k(t) are the exact projections.
#pragma once

#include <cstdint>
#include <vector>

#include "amrg/container.h"
#include "amrg/status.h"

namespace amrg {

struct MorphTargets {
  size_t vertex_count = 0, frame_count = 0;
  // targets[k][3 v + a]: component a of target k at base vertex v (bind space).
  std::vector<std::vector<float>> targets;
  // weights[t * K + k]: weight of target k in segment frame t.
  std::vector<float> weights;
  // Largest distance over every vertex and frame between the skinned,
  // morphed base vertex and the corrected decode (in exact arithmetic; the
  // glTF adds float32 rounding), in the segment's units: the basis's
  // truncation plus blend_error.
  double max_error = 0;
  // What no target can carry: vertex-frames whose joints' rotations nearly
  // cancel (the blend M is near singular), and the largest distance left there.
  size_t blend_limited = 0;
  double blend_error = 0;
};

// The morph targets of a bound segment with corrections. `tolerance`: the
// largest distance wanted (segment units); at most `max_targets` targets
// (then max_error says what was reached). Deterministic.
StatusOr<MorphTargets> CorrectionMorphTargets(const EncodedSegment& segment, double tolerance, size_t max_targets);

}  // namespace amrg

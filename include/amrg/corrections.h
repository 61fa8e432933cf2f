// Stage 6b: per-vertex corrections on top of the pose layer (CORR chunk).
//
// The pose layer (stage 6, reconstruct.h) moves the base mesh with the node
// transforms; what it cannot follow (cloth folds, muscle bulges, the pose
// fit's own error) is left. For a consistent-connectivity segment, where
// base vertex v is input vertex v in every frame, the encoder stores per
// frame and per vertex the residual x_v(t) − p_v(t) between the input and
// the decoder's skinned position, quantised, in the vertex's local frame:
//
//   L_v(t) = R_j(t) · B_v,   B_v = [t1 t2 n] (base-frame tangents and normal)
//
// where j is the node with the largest skin weight of v. The residual of a
// vertex that rides rigidly on its node is constant in that frame, so the
// temporal prediction (the previous frame's value) removes most of it.
//
// Closed loop, error bound. Values are absolute (x ≈ p + L q·step, not a
// quantised difference), and the encoder computes p_v(t) with the decoder's
// own code from the decoder's own data (canonical base mesh, derived
// binding, quantised tracks). Its quantiser (AppendQuantizedFrame) keeps
// each component within λ/2 steps of its target, λ ≥ 1 (a value keeps its
// prediction while that is close enough: a zero to code), on a grid λ times
// finer than the bound alone needs, so every decoded vertex is within
//   λ · sqrt(normal_step² + 2·tangent_step²) / 2
// of its input position. With the same faces on both sides, every point of
// a decoded triangle is then within that distance of the same barycentric
// point of the input triangle, so the bound holds for the surface distance
// in both directions (Hausdorff) too.
#pragma once

#include <array>
#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/reconstruct.h"
#include "amrg/status.h"

namespace amrg {

// Per vertex, the sum of its faces' cross products (twice their area times
// their unit normal): the area-weighted normal, not normalised. Faces with an
// index out of range or a non-finite cross product are skipped.
std::vector<Vec3> AreaWeightedNormalSums(const Frame& mesh);

// The CorrectionFrames (encoded_sequence.h) of a base mesh and its binding.
// Deterministic from the two, on both sides.
CorrectionFrames ComputeCorrectionFrames(const Frame& base, const SkinBinding& binding);

// The steps that meet a bound: the largest normal step with
// sqrt(n² + 2 (ratio·n)²)/2 ≤ bound (tangent step = ratio × normal step),
// shrunk by a relative 1e-6 for rounding.
CorrectionSteps StepsForBound(double bound, double tangent_ratio);
// The bound the steps guarantee: sqrt(normal² + 2·tangent²) / 2.
double BoundOfSteps(const CorrectionSteps& steps);

// The local frame of vertex v in segment frame t: R_{node(v)}(t) · B_v.
Mat3 LocalFrame(const CorrectionFrames& frames, const std::vector<RigidTransform>& transforms, size_t v);

// Encoder: each vertex's residual target − posed in its local frame, in
// units of `steps` (what AppendQuantizedFrame quantises); non-finite where
// the target is. `posed` and `target` have the same vertex count.
std::vector<std::array<double, 3>> LocalResiduals(const std::vector<Vec3>& posed, const std::vector<Vec3>& target,
                                                  const CorrectionFrames& frames,
                                                  const std::vector<RigidTransform>& transforms,
                                                  const CorrectionSteps& steps);

// Decoder (and the encoder's check): positions += L_v (q ∘ steps) for every
// vertex. `values` has one entry per vertex.
void ApplyCorrections(const std::array<int32_t, 3>* values, const CorrectionFrames& frames,
                      const std::vector<RigidTransform>& transforms, const CorrectionSteps& steps,
                      std::vector<Vec3>& positions);

// Welded corrections (EncodedSegment::welded_corrections): the vertices of
// each group at one rest position (CorrectionFrames::coincident) move to
// the group's mean. Each is within the bound of the group's shared goal,
// so the mean is too.
void WeldCopies(const CorrectionFrames& frames, std::vector<Vec3>& positions);

// Segment frame `frame` of a segment with corrections: the pose layer
// (kSkin) plus the frame's corrections, with one NodeTransforms for both.
// `frames` from ComputeCorrectionFrames(segment.base_mesh.mesh,
// segment.binding) (BindSegments keeps them in segment.correction_frames).
Status ReconstructCorrected(const EncodedSegment& segment, const CorrectionFrames& frames, uint32_t frame,
                            std::vector<Vec3>& positions);

}  // namespace amrg

// Stage 6c: corrections of a remeshed (tracked) segment.
//
// A tracked segment's frames have their own vertices and faces, so there is
// no input vertex to correct a base vertex towards (stage 6b's residual).
// What there is: the frame's surface. Each base vertex, posed by the pose
// layer, is moved along its local normal n_v(t) = R_j(t) B_v e_3 (the third
// axis of its correction frame, corrections.h) onto the input surface: the
// signed offset s with posed + s·n on the surface, found by a few Newton
// steps on the distance along the line. Where the line misses the surface
// the vertex goes to its closest surface point instead, and copies of one
// position share one goal; welded (format 1.7, CORW) they decode at their
// mean, so the seams stay closed. Mostly the normal component alone is coded (zero
// tangents cost a few bits per frame), in the CORR chunk of stage 6b: the
// decoder is the same.
//
// What is and is not bounded. Every corrected vertex lies within the
// quantisation error of its goal, and the goal is on the surface where the
// Newton steps converged or the closest point was taken. The surface
// between the base vertices is not bounded (a fold narrower than the base
// mesh's triangles stays), nor is a part of the input the base mesh does not
// cover; the encoder measures and reports what is left (FrameQuality).
#pragma once

#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/metrics.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

struct SurfaceFitOptions {
  int newton_steps = 3;
  // |offset| at most this (absolute units); a vertex that would move
  // farther keeps offset 0 (its nearest surface is another part).
  double max_offset = 0;
  // A vertex whose normal line ends farther than this from the surface
  // (a tip, a crease the line misses) moves to its closest surface point
  // instead: two tangent components more to code, for that vertex only.
  // 0: normal moves only.
  double off_normal_distance = 0;
};

// Per vertex: the signed offset along `normals[v]` (unit) that brings
// `posed[v]` closest to `surface`, the best of the Newton iterates; 0 where
// no iterate comes closer than the posed vertex itself or |offset| would
// exceed max_offset. Parallel; deterministic.
std::vector<double> NormalOffsetsToSurface(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                           const SurfaceDistance& surface, const SurfaceFitOptions& options);

// Base vertices at one position (a crack of the input, a vertex split where
// the surface is not a manifold): moved apart, they tear the surface. Every
// copy gets the landing point of its representative (the first vertex at
// that position), searched along the normal of all the copies' faces.
// The groups are `frames.coincident` (ComputeCorrectionFrames of `base`,
// none where a position is not finite: every vertex alone).
struct CoincidentVertices {
  std::vector<uint32_t> representative;  // per vertex; itself where alone
  std::vector<Vec3> rest_normal;         // at representatives of shared positions (unit, rest pose)
  std::vector<uint32_t> shared;          // every vertex whose position another shares, ascending
};
CoincidentVertices FindCoincidentVertices(const Frame& base, const CorrectionFrames& frames);

// Where each posed base vertex goes in one frame (the corrections' targets):
// along its normal onto `surface` (NormalOffsetsToSurface); to its closest
// surface point where the normal line misses it (off_normal_distance),
// within max_offset of the posed vertex. Copies of one position share their
// representative's goal. `off_normal[v]`: the goal is not on v's normal line
// (its tangent components are coded).
struct SurfaceGoals {
  std::vector<Vec3> goal;
  std::vector<uint8_t> off_normal;
  size_t closest_moves = 0;  // vertices sent to their closest point
};
StatusOr<SurfaceGoals> FitGoalsToSurface(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                         const CoincidentVertices& coincident, const SurfaceDistance& surface,
                                         const SurfaceFitOptions& options);

// The encoder's half of one frame: quantises (AppendQuantizedFrame; the
// normal component alone where the goal is on the normal line) the moves
// that put the segment's posed base vertices at their goals on the input
// frame's surface (`input`: SurfaceDistance::Build of its positions and
// triangles; FitGoalsToSurface), and returns the decoded positions (the pose
// layer plus the quantised corrections, bit for bit the decoder's).
// `segment` is bound (binding as the decoder derives it), `frames` its
// correction frames, `t` the next frame of `corrections`.
StatusOr<std::vector<Vec3>> AppendSurfaceCorrectionFrame(const EncodedSegment& segment,
                                                         const CorrectionFrames& frames,
                                                         const CoincidentVertices& coincident, uint32_t t,
                                                         const SurfaceDistance& input, const CorrectionSteps& steps,
                                                         double slack, const SurfaceFitOptions& fit,
                                                         VertexCorrections* corrections);

}  // namespace amrg

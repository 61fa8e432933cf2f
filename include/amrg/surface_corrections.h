// Stage 6c: corrections of a remeshed (tracked) segment.
//
// A tracked segment's frames have their own vertices and faces, so there is
// no input vertex to correct a base vertex towards (stage 6b's residual).
// What there is: the frame's surface. Each base vertex, posed by the pose
// layer, is moved along its local normal n_v(t) = R_j(t) B_v e_3 (the third
// axis of its correction frame, corrections.h) onto the input surface: the
// signed offset s with posed + s·n on the surface, found by a few Newton
// steps on the distance (closest point, its offset along n, again). Only the
// normal component is coded (the two tangent components are zero: a few
// bits per frame), in the CORR chunk of stage 6b: the decoder is the same.
//
// What is and is not bounded. Every corrected vertex lies within the
// quantisation error (half a normal step) of where the offset put it, and
// that point is on the surface where the Newton steps converged. The surface
// between the base vertices is not bounded (a fold narrower than the base
// mesh's triangles stays), nor is a part of the input the base mesh does not
// cover; the encoder measures and reports what is left (FrameQuality).
#pragma once

#include <vector>

#include "amrg/container.h"
#include "amrg/metrics.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

struct SurfaceFitOptions {
  int newton_steps = 3;
  // |offset| at most this (absolute units); a vertex that would move
  // farther keeps offset 0 (its nearest surface is another part).
  double max_offset = 0;
};

// Per vertex: the signed offset along `normals[v]` (unit) that brings
// `posed[v]` closest to `surface`, the best of the Newton iterates; 0 where
// no iterate comes closer than the posed vertex itself or |offset| would
// exceed max_offset. Parallel; deterministic.
std::vector<double> NormalOffsetsToSurface(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                           const SurfaceDistance& surface, const SurfaceFitOptions& options);

// The encoder's half of one frame: quantises (AppendQuantizedFrame, normal
// component only) the offsets that put the segment's posed base vertices
// onto `input`'s surface, and returns the decoded positions (the pose layer
// plus the quantised corrections, bit for bit the decoder's).
// `segment` is bound (binding as the decoder derives it), `frames` its
// correction frames, `t` the next frame of `corrections`.
StatusOr<std::vector<Vec3>> AppendSurfaceCorrectionFrame(const EncodedSegment& segment,
                                                         const CorrectionFrames& frames, uint32_t t,
                                                         const Frame& input, const CorrectionSteps& steps,
                                                         double slack, const SurfaceFitOptions& fit,
                                                         VertexCorrections* corrections);

}  // namespace amrg

// Stage 8b: the encoder's measure of a remeshed frame, proven rather than
// sampled.
//
// A decoded remeshed frame and its input are two tessellations of nearly one
// surface. Samples of them can only underestimate the largest distance
// between them (the Hausdorff distance); until 2026-12-22 the encoder
// therefore held tracked frames to 0.8 of the bound by a sampled measure,
// and a frame it passed could still lie beyond the bound between its
// samples. Here every point of every triangle of one mesh is proven within a
// distance of the other surface: the distance to a surface is 1-Lipschitz
// and every point of a triangle is within CornerCoverRadius of a corner;
// the distance to one surface triangle is convex, so a triangle whose
// corners are all within the limit of one of the corners' closest triangles
// is within it; where neither settles a triangle, it is split at its edge
// midpoints, down to 1/64 of its edges, and a piece unproven there counts
// as beyond. "Within" is a proof up to the rounding of the closest points.
//
// Used by the local patches' search (frame_patch.h: which triangles go and
// come) and by the tracked pass (whether a decoded frame keeps the bound).
#pragma once

#include <cstdint>
#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"
#include "amrg/surface_distance.h"

namespace amrg {

// The largest distance from a point of triangle (a, b, c) to its nearest
// corner: the circumradius where every angle is acute (the circumcentre
// lies inside and is that far from all three), else the distance from an
// end of the longest edge to where a shorter edge's perpendicular bisector
// meets it (at most half the longest edge). At most the longest edge / √3
// (equilateral); rounded up by a relative 1e-12.
double CornerCoverRadius(const Vec3& a, const Vec3& b, const Vec3& c);

// What the proof of one mesh against a surface found.
struct ProvenTriangles {
  // Per triangle: 1 where some point of it may be farther than the limit
  // from the surface (not proven within), 0 where every point is proven
  // within.
  std::vector<uint8_t> beyond;
  // Per triangle: the largest distance measured on it (below).
  std::vector<double> largest;
  // The largest distance from a point the proof measured (every vertex a
  // triangle uses, every split point) to the surface: a lower bound of the
  // one-sided Hausdorff distance (where nothing is beyond, the limit is an
  // upper bound of it).
  double largest_measured = 0;
  // Root mean square of the distances of the vertices the triangles use
  // (each counted once).
  double vertex_rms = 0;
  // With ProofOptions::record_leant (else empty): what the proof of each
  // triangle leant on, so that a proof against a part of the surface can
  // keep it (StillProvenOn): per vertex the
  // surface triangle nearest to it (kInvalidIndex for a vertex no triangle
  // uses); per triangle, split_triangles[split_offsets[f] ..
  // split_offsets[f + 1]) the surface triangles of its split points (the
  // nearest, or the one a search stopped at within its target).
  std::vector<uint32_t> corner_triangle;
  std::vector<uint32_t> split_offsets;
  std::vector<uint32_t> split_triangles;
  size_t beyond_count() const;
};

struct ProofOptions {
  // One entry per triangle: the triangles where it is 0 are not proven
  // (beyond 0, largest 0) and their vertices not queried, unless a proven
  // triangle uses them; vertex_rms is then over the vertices queried.
  const std::vector<uint8_t>* only = nullptr;
  // Keep what each triangle's proof leant on (ProvenTriangles::
  // corner_triangle, split_offsets, split_triangles), for StillProvenOn.
  bool record_leant = false;
};

// Proves each triangle of (positions, triangles) within `limit` (absolute,
// > 0) of `surface`. Parallel; the result does not depend on the thread
// count.
ProvenTriangles ProveTrianglesWithin(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                                     const SurfaceDistance& surface, double limit,
                                     const ProofOptions& proof_options = {});

// Whether triangle `f`, proven within the limit of a surface by `proof`,
// is so of the part of that surface kept (`removed`: 1 per surface
// triangle not kept) by the same argument: every surface triangle its
// proof leant on (its corners' nearest, its split points') is kept, so the
// Lipschitz tests' distances are upper bounds on the part too and the
// convexity tests' triangles are there. Its `largest` stands too (those
// exact distances are to kept triangles). False where the proof did not
// record what it leant on.
bool StillProvenOn(const ProvenTriangles& proof, const std::vector<Triangle>& triangles, size_t f,
                   const std::vector<uint8_t>& removed);

// Both directions of the surface distance between an input frame and its
// decoded frame, proven against `limit` (absolute).
struct ProvenFrameDistance {
  // Every point of each surface is within the limit of the other.
  bool within = false;
  // The larger of the two directions' ProvenTriangles::largest_measured.
  double largest_measured = 0;
  // The larger of the two directions' vertex RMS.
  double vertex_rms = 0;
  // The decoded frame's triangles against the input's surface, and the
  // input's against the decoded frame's (recording what it leant on: the
  // local patch's search keeps it where that is not removed).
  ProvenTriangles decoded, input;
};

// `input_surface`: SurfaceDistance::Build of the input's positions and
// triangles. Fails (kInvalidData) where the decoded frame has no triangle of
// non-zero area.
StatusOr<ProvenFrameDistance> ProveFrameDistance(const Frame& input, const SurfaceDistance& input_surface,
                                                 const Frame& decoded, double limit);

}  // namespace amrg

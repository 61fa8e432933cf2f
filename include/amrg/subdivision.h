// Stage 6c's finer mesh: midpoint subdivision of a remeshed segment's base
// mesh (format 1.6, the CORS chunk).
//
// A tracked remeshed frame is decoded as the base mesh, posed, with each
// vertex moved onto the frame's surface. Between the vertices the decoded
// triangles are chords of a surface the frame tessellates differently, so
// two piecewise-linear surfaces meet: where the surface bends, their
// distance is about twice a triangle's sagitta, whatever the corrections'
// step (measured on `amrg-synth --remesh`, 20k triangles: 0.20–0.25 % of the
// diagonal at every bound from 1 to 0.1 %). V-DMC's answer, taken here:
// split every base triangle into four at its edge midpoints (once or twice),
// move the new vertices onto the surface too, and the chords are halved.
//
// The subdivided mesh is derived, never stored, identically by encoder and
// decoder from the canonical base mesh and its binding:
// - vertices: the base vertices first (same indices), then one per distinct
//   edge {a, b} in order of first appearance (triangles in order, edges
//   (c0,c1), (c1,c2), (c2,c0)), at 0.5·(p_a + p_b);
// - triangles: base triangle f (a, b, c) with midpoints ab, bc, ca becomes
//   4f … 4f+3: (a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca);
// - per-corner UVs the same way over the UV triangles, colours the rounded
//   mean, each child the parent's material;
// - the binding of a midpoint: its endpoints' weights summed per node, the
//   four largest kept (ties: the smaller node), rescaled to weight_one
//   (SubdivideBinding; FORMAT.md §CORS has the rounding).
// A second level subdivides the first level's result.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

// At most this many levels (16 times the triangles).
constexpr uint32_t kMaxSubdivisionLevels = 2;

// One level of midpoint subdivision: the finer mesh, and per new vertex
// (index base_vertex_count + i) its two parents.
struct MidpointSubdivision {
  Frame mesh;
  std::vector<std::array<uint32_t, 2>> parents;
};
// kInvalidData where a triangle names a vertex out of range, or the result
// would exceed ContainerLimits' vertex or triangle counts.
StatusOr<MidpointSubdivision> SubdivideMidpoint(const Frame& base);

// Triangles alone (what the corrections' codec needs: the neighbours), for
// `levels` levels; the vertex count of the result in *vertex_count. The
// same checks as SubdivideMidpoint.
StatusOr<std::vector<Triangle>> SubdivideTriangles(const std::vector<Triangle>& triangles, size_t vertex_count,
                                                   uint32_t levels, size_t* subdivided_vertex_count);

// The binding of the subdivided mesh: the base vertices keep theirs, each
// new vertex gets its parents' combined (above). `binding` has one entry per
// base vertex.
SkinBinding SubdivideBinding(const SkinBinding& binding, const std::vector<std::array<uint32_t, 2>>& parents);

// `levels` levels of both; levels = 0 gives the inputs back.
struct SubdividedBase {
  Frame mesh;
  SkinBinding binding;
};
StatusOr<SubdividedBase> SubdivideBase(const Frame& base, const SkinBinding& binding, uint32_t levels);

}  // namespace amrg

// Stage 1b: the surface the geodesic graph is built on.
//
// The frame is kept untouched for output; this is a separate, welded and
// cleaned copy: vertices with equal positions are merged (UV seams, glTF
// exports), faces that cannot carry geodesics are dropped, pieces that nearly
// touch are joined by gap bridges (gap_bridges.h), tiny floating components
// are left out of the graph. Each rule is counted in CleanReport. Unwelded
// exports (duplicated seam vertices, non-manifold edges, dozens of pieces)
// are normal input: nothing here fails on them.
#pragma once

#include <vector>

#include "amrg/gap_bridges.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

// The rules, in the order they are applied:
//  1. A vertex with a NaN/Inf coordinate is left out (frame_to_welded =
//     kInvalidIndex); every face using it is dropped (nonfinite_faces).
//  2. Weld: in frame-vertex order, each finite vertex joins the lowest welded
//     vertex within weld_tolerance x bounding-box diagonal of it (Euclidean
//     distance to that welded vertex's position, which is the position of its
//     lowest frame vertex), else starts a new one. Exactly equal positions
//     always weld (also with tolerance 0). Spatial hash with cells of twice
//     the tolerance: O(#V) expected, deterministic.
//  3. A face is degenerate (dropped) when two of its corners weld together or
//     its area is <= 1e-14 x diagonal^2 (zero up to rounding).
//  4. A face with the same three welded vertices as an earlier face (either
//     orientation) is a duplicate (dropped); the earliest one is kept.
//  5. Edges are counted on the kept faces: boundary (1 face), non-manifold
//     (> 2 faces); both are kept and reported.
//  6. Pieces: connected by kept faces; ids in order of their lowest welded
//     vertex. A welded vertex no kept face uses (isolated_vertices) is a
//     piece of its own with area 0.
//  7. Components: pieces joined by gap bridges (FindGapBridges with gap =
//     bridge_gap x diagonal; none when there is one piece or bridge_gap is
//     0); ids in order of their lowest welded vertex. A component whose area
//     is below tiny_component_share x total area, or that has no face, is
//     tiny: component_in_graph = false. μ and the Reeb graph work on
//     components, so a hand bridged to its forearm is one shape.
struct CleanOptions {
  // Vertices closer than weld_tolerance x bounding-box diagonal are merged.
  double weld_tolerance = 1e-7;
  // Components whose area is below this share of the frame's total area are
  // "tiny": kept in the mesh, excluded from the Reeb graph.
  double tiny_component_share = 0.002;
  // Pieces closer than bridge_gap x bounding-box diagonal are bridged into
  // one component (gap_bridges.h for the choice of 0.5 %); 0: no bridges.
  double bridge_gap = kDefaultBridgeGap;
};

struct CleanReport {
  size_t welded_vertices = 0;        // frame vertices merged into another
  size_t nonfinite_vertices = 0;     // NaN/Inf positions (their faces dropped)
  size_t nonfinite_faces = 0;        // faces dropped because a corner is NaN/Inf
  size_t degenerate_faces = 0;       // repeated vertex after welding, or zero area
  size_t duplicate_faces = 0;        // same vertex set as an earlier face
  size_t nonmanifold_edges = 0;      // edges with > 2 faces (kept; reported)
  size_t boundary_edges = 0;         // edges with 1 face, after welding
  size_t pieces = 0;                 // connected by faces (isolated vertices included)
  size_t bridges = 0;                // gap bridges between pieces
  size_t bridged_pieces = 0;         // pieces joined to another by bridges (= pieces - components)
  size_t components = 0;             // pieces joined by bridges (graph ones + tiny)
  size_t tiny_components = 0;        // of those, excluded from the graph
  size_t tiny_component_faces = 0;
  size_t isolated_vertices = 0;      // welded vertices used by no kept face (own components)
  size_t kept_faces = 0;             // = CleanMesh::triangles.size()
};

// The welded surface. Every index in here is a welded index unless named frame_.
struct CleanMesh {
  std::vector<Vec3> positions;               // #W welded vertices
  std::vector<Triangle> triangles;           // #T kept faces (welded indices)
  std::vector<uint32_t> triangle_to_frame;   // #T -> frame triangle index
  std::vector<uint32_t> frame_to_welded;     // #V frame vertex -> welded vertex, kInvalidIndex if non-finite
  std::vector<uint32_t> welded_to_frame;     // #W -> first frame vertex (lowest index) welded into it
  std::vector<uint32_t> piece;               // #W face-connected piece id (0..pieces-1), by lowest vertex
  std::vector<GapBridge> bridges;            // between welded vertices of different pieces, sorted
  std::vector<uint32_t> component;           // #W component id (0..components-1): pieces joined by bridges
  std::vector<double> component_area;        // per component
  std::vector<bool> component_in_graph;      // false for tiny components
  std::vector<Rgb8> colors;                  // #W (first frame vertex's colour), empty if none
  double total_area = 0;                     // sum of kept triangle areas
  CleanReport report;
};

// Fails only when nothing usable is left (no finite vertex, no face:
// InvalidData) or the frame is inconsistent (index out of range,
// negative tolerance: InvalidArgument). Deterministic.
StatusOr<CleanMesh> CleanFrame(const Frame& frame, const CleanOptions& options = {});

// Rules 1-3 alone, for a caller that needs only the weld: positions,
// frame_to_welded, welded_to_frame, and the faces that survive rule 3
// (duplicates still in; no pieces, components or bridges). Fails exactly
// where CleanFrame fails, and where it succeeds the weld is CleanFrame's.
StatusOr<CleanMesh> WeldFrame(const Frame& frame, const CleanOptions& options = {});

}  // namespace amrg

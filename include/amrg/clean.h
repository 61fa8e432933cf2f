// Stage 1b: the surface the geodesic graph is built on.
//
// The frame is kept untouched for output; this is a separate, welded and
// cleaned copy: vertices with equal positions are merged (UV seams, glTF
// exports), faces that cannot carry geodesics are dropped, tiny floating
// components are left out of the graph. Each rule is counted in CleanReport.
#pragma once

#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

struct CleanOptions {
  // Vertices closer than weld_tolerance x bounding-box diagonal are merged.
  double weld_tolerance = 1e-7;
  // Components whose area is below this share of the frame's total area are
  // "tiny": kept in the mesh, excluded from the Reeb graph.
  double tiny_component_share = 0.002;
};

struct CleanReport {
  size_t welded_vertices = 0;        // frame vertices merged into another
  size_t nonfinite_vertices = 0;     // NaN/Inf positions (their faces dropped)
  size_t degenerate_faces = 0;       // repeated vertex after welding, or zero area
  size_t duplicate_faces = 0;        // same vertex set as an earlier face
  size_t nonmanifold_edges = 0;      // edges with > 2 faces (kept; reported)
  size_t boundary_edges = 0;         // edges with 1 face, after welding
  size_t components = 0;             // connected components (graph ones + tiny)
  size_t tiny_components = 0;        // of those, excluded from the graph
  size_t tiny_component_faces = 0;
};

// The welded surface. Every index in here is a welded index unless named frame_.
struct CleanMesh {
  std::vector<Vec3> positions;               // #W welded vertices
  std::vector<Triangle> triangles;           // #T kept faces (welded indices)
  std::vector<uint32_t> triangle_to_frame;   // #T -> frame triangle index
  std::vector<uint32_t> frame_to_welded;     // #V frame vertex -> welded vertex, kInvalidIndex if non-finite
  std::vector<uint32_t> welded_to_frame;     // #W -> first frame vertex (lowest index) welded into it
  std::vector<uint32_t> component;           // #W connected component id (0..components-1), by lowest vertex
  std::vector<double> component_area;        // per component
  std::vector<bool> component_in_graph;      // false for tiny components
  std::vector<Rgb8> colors;                  // #W (first frame vertex's colour), empty if none
  double total_area = 0;                     // sum of kept triangle areas
  CleanReport report;
};

// Fails only when nothing usable is left (no finite vertex, no face).
StatusOr<CleanMesh> CleanFrame(const Frame& frame, const CleanOptions& options = {});

}  // namespace amrg

// Stage 2: μ, the integral geodesic function (Hilaga et al. 2001; paper eq. 1).
//
//   μ(v) = Σ_i g(v, b_i) · area(b_i)
//
// over K base points b_i spread evenly on the surface, area(b_i) the area of
// the surface closer (geodesically) to b_i than to any other base point, g
// the Dijkstra distance on the edge graph (mesh edges, unfolded shortcuts and
// the gap bridges between pieces). Normalised per component (pieces joined
// by gap bridges, clean.h), so a character in many pieces has one μ field:
// μ_N = (μ − μ_min) / (μ_max − μ_min) ∈ [0, 1].
//
// Base points: farthest-point sampling in 3D within each component, started
// at the vertex farthest from the component's area centroid, so the choice
// moves with the mesh under rotation, translation and uniform scale. Each
// component gets K · area share of them (at least 4). The distances from all
// K base points come from one multi-source sweep (MultiSourceDistances, one
// thread); each has its own slot and slots are summed in base-point order.
//
// The proxy (meshes of at least 128 vertices per base point): the Dijkstra
// runs were most of μ's time, so they run on a coarser graph, clusters of a
// vertex and its free neighbours (about a quarter of the vertices), joined
// wherever one vertex reaches both. Each vertex's distance is carried back
// by one more step: the least, over the seeds of its own and its
// neighbours' clusters, of the seed's distance plus the straight way to it.
// μ is an integral of those distances, so the coarser graph's errors mostly
// average out; the low-pass then runs on the mesh's edges (docs/GRAPH.md;
// tests: PaperProperties.*, MuProxy.*).
#pragma once

#include <vector>

#include "amrg/clean.h"
#include "amrg/status.h"

namespace amrg {

struct MuOptions {
  int base_points = 32;  // K over the whole surface
  // Dijkstra on the proxy (above) where the mesh has at least this many
  // vertices per base point; on every vertex, with shortcuts, below (a
  // small mesh is fast anyway, and its clusters would be coarse against its
  // features: the 2.5k-vertex star differs by up to 0.1 in μ_N). 0: always
  // the proxy; a huge value: never.
  int proxy_min_vertices_per_base_point = 128;
  // 0: all hardware threads. μ itself runs on one (a second did not pay,
  // geodesic.cpp); the encoder's other stages read it from here.
  int threads = 0;
  // μ is diffused over σ = smoothing x base-point spacing to remove the
  // ripple of the K-point quadrature (see geodesic.cpp); 0 disables.
  double smoothing = 0.2;
  int max_smoothing_steps = 64;
  // Normalisation floor for compact shapes (see geodesic.cpp); 0 disables.
  double min_relative_span = 0.05;
};

struct MuField {
  std::vector<double> mu;                // #W normalised μ_N per welded vertex, in [0,1]; 0 outside graph components
  std::vector<double> mu_raw;            // #W unnormalised μ
  std::vector<uint32_t> base_points;     // welded vertex ids of the b_i
  std::vector<double> base_point_area;   // area(b_i)
};

StatusOr<MuField> ComputeMu(const CleanMesh& mesh, const MuOptions& options = {});

// Edge graph in compressed-row form (mesh edges, shortcuts, gap bridges),
// shared by μ and the tests.
struct EdgeGraph {
  std::vector<uint32_t> offsets;  // #W+1
  std::vector<uint32_t> targets;
  std::vector<double> lengths;
};
EdgeGraph BuildEdgeGraph(const CleanMesh& mesh);

// Mesh edges alone, each once per direction, with their lengths (or
// without: `lengths` left empty).
EdgeGraph BuildMeshEdgeGraph(const CleanMesh& mesh, bool with_lengths = true);

// The proxy graph μ's Dijkstra runs on (see above).
struct MuProxy {
  std::vector<uint32_t> seed;           // node -> welded vertex it sits at
  std::vector<uint32_t> cluster;        // #W welded vertex -> node
  EdgeGraph graph;                      // over nodes: clusters that touch, bridges
  std::vector<uint32_t> reach_offsets;  // #W+1: the nodes a vertex reaches in one step
  std::vector<uint32_t> reach_nodes;
  std::vector<double> reach_lengths;    // |vertex − seed|
};
MuProxy BuildMuProxy(const CleanMesh& mesh, const EdgeGraph& mesh_edges, const std::vector<uint32_t>& base_points);

// Single-source Dijkstra distances (infinity where unreachable).
void DijkstraDistances(const EdgeGraph& graph, uint32_t source, std::vector<double>& distance);

// The shortest-path distances from every source at once, node-major
// (d[node * S + s], S = sources.size()), by sweeps over `order` (each node
// once): DijkstraDistances' values to the bit for any order; a good one
// (μ's: along the mesh's longest axis) takes fewer sweeps.
std::vector<double> MultiSourceDistances(const EdgeGraph& graph, const std::vector<uint32_t>& sources,
                                         const std::vector<uint32_t>& order);

// Per-vertex area: a third of each incident kept triangle.
std::vector<double> VertexAreas(const CleanMesh& mesh);

}  // namespace amrg

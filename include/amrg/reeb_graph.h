// Stages 3-4: the augmented multiresolution Reeb graph (aMRG) of a frame.
//
// Finest level R: [0,1] is cut into 2^R intervals of μ_N. Each triangle is
// split exactly along the iso-lines μ_N = k / 2^R (μ is linear on a
// triangle), so every piece lies inside one interval; a node is a connected
// union of pieces of one interval (pieces connect across shared edges), and an
// edge links nodes whose pieces are the two sides of one iso-line segment.
// Level r-1 merges intervals by pairs: its nodes are the connected unions of
// level-r nodes of intervals 2j and 2j+1. Node areas sum to the total graph
// area at every level.
//
// Fragments: a level-R node that is a leaf (one neighbour) and holds less than
// `fragment_share` of its component's area is merged into its neighbour. It is
// a sliver where μ barely crosses an iso-line, not a limb; merging a leaf adds
// no adjacency, so the graph stays a Reeb graph. One pass, no cascade.
//
// Attributes (paper §3.2): relative area, μ range, barycentre, principal axes,
// mean colour, and Up_N / Down_N / Up_E / Down_E with the terminal rule at
// level R, summed from children at coarser levels.
#pragma once

#include <vector>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/status.h"

namespace amrg {

struct ReebOptions {
  int levels = 4;                 // R
  double fragment_share = 0.001;  // see above; 0 disables merging
};

struct ReebNode {
  int interval = 0;               // interval index at this node's level, 0..2^r-1
  uint32_t component = 0;         // CleanMesh component
  double area = 0;                // relative: share of the graph's total area
  double mu_min = 0, mu_max = 0;  // μ_N range actually covered
  Vec3 position = Vec3::Zero();   // area barycentre
  Mat3 axes = Mat3::Identity();   // principal axes, columns, largest variance first
  Vec3 extent = Vec3::Zero();     // standard deviation along each axis
  Vec3 color = Vec3::Zero();      // mean colour in [0,1] (zero when no colour)
  int up_n = 0, down_n = 0, up_e = 0, down_e = 0;
  int parent = -1;                // node index at level r-1; -1 at r = 0
  std::vector<int> children;      // node indices at level r+1
  std::vector<int> neighbors;     // node indices at this level, sorted
};

struct ReebLevel {
  int r = 0;
  std::vector<ReebNode> nodes;
};

struct ReebGraph {
  int levels = 0;                       // R
  std::vector<ReebLevel> level;         // level[r], r = 0..R
  double total_area = 0;                // absolute area covered by the graph
  bool has_color = false;
  // Finest-level node of each welded vertex (kInvalidIndex outside the graph).
  std::vector<uint32_t> vertex_node;
  // Finest-level node of each kept triangle's largest piece.
  std::vector<uint32_t> triangle_node;
  size_t merged_fragments = 0;

  const ReebLevel& finest() const { return level.back(); }
  size_t edge_count(int r) const;
};

// Regions are connected across mesh edges and across the mesh's gap bridges
// (clean.h): a region, and so a node, spans the pieces of a character that
// touch or nearly touch. A bridge whose ends lie in different intervals is a
// graph edge.
StatusOr<ReebGraph> BuildReebGraph(const CleanMesh& mesh, const MuField& mu,
                                   const ReebOptions& options = {});

// graph.vertex_node, with every welded vertex outside the graph (a tiny
// piece: an eye, a button, a feather farther than the bridge gap; an
// isolated vertex) given the node of the nearest graph vertex, so that it
// follows the body it sits on instead of standing still. Graph vertices
// keep their node. Deterministic (ties to the lowest vertex id).
std::vector<uint32_t> VertexNodesWithHosts(const CleanMesh& mesh, const ReebGraph& graph);

}  // namespace amrg

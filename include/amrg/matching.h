// Stage 5a: topology matching of two augmented multiresolution Reeb graphs
// (paper §4.1, after Hilaga et al. 2001 and Tierny's aMRG matching).
//
// MatchGraphs(a, b) pairs the nodes of graph `a` (frame t) with those of graph
// `b` (frame t+1), level by level, coarse to fine. At every level:
//
//  1. Candidates (Hilaga's rule): node a may match node b only if b's parent
//     is one of the matches of a's parent (level 0: any root of the same
//     kind), their intervals differ by at most `max_interval_shift`, and
//     their distance (a's predicted position to b's position) is below
//     `position_gate` x the graph's size. A node whose parent found no match
//     is free of the parent rule (the other gates still apply).
//  2. Terminal nodes first: terminals of a (level R: Up_E or Down_E set; coarser
//     levels: at most one neighbour) are paired with terminals of b by an
//     optimal assignment on the cost below.
//  3. Label propagation: from every matched pair, the unmatched neighbours of
//     the two nodes are paired by an optimal assignment (they carry the label
//     of the branch they were reached from); new pairs propagate in turn,
//     cheapest first. A step up in μ must map to a step up (the interval
//     difference to the matched neighbour agrees within one interval).
//  4. The nodes still free are paired by an optimal assignment among the free
//     candidates.
//  5. Many-to-one and one-to-many: a node of a still unmatched takes its
//     cheapest candidate even if that one is taken (e.g. a hand touching the
//     body: its terminal is gone, it joins the node of the loop it merged
//     into); then every node of b still unmatched joins its cheapest
//     candidate of a (a region that split). Both need a cost below
//     `multi_gate`, and both ignore the interval window (a topology change
//     moves μ: the hand that touches the hip drops to the hip's intervals).
//
// Cost of a pair (each term dimensionless, then weighted):
//   position  |p̂_a - p_b| / (position_sigma · L)   p̂_a the predicted position, L
//             the diagonal of b's node positions' bounding box
//   area      |A_a - A_b| / max(A_a, A_b)           relative areas
//   mu        (|μmin_a - μmin_b| + |μmax_a - μmax_b|) / (2 · interval width)
//   axes      (1 - |e_a · e_b|) · anisotropy        principal axis, anisotropy
//             = 1 - extent2/extent1 of the less elongated of the two
//   color     |c_a - c_b| (RGB in [0,1]), only when both graphs have colour
//   topology  |ΔUp_N| + |ΔDown_N| + |ΔUp_E| + |ΔDown_E|, divided by
//             max(1, σ_a, σ_b) with σ = Up_N + Down_N + Up_E + Down_E
// Pairs with a cost above `gate` are never made one-to-one; step 5 uses the
// position term plus `multi_other_scale` x the others, against `multi_gate`.
//
// Nothing here knows what the shape is: no count of limbs, no named parts.
#pragma once

#include <vector>

#include "amrg/reeb_graph.h"
#include "amrg/types.h"

namespace amrg {

struct MatchOptions {
  double w_position = 1.0;
  double w_area = 0.5;
  double w_mu = 0.5;
  double w_axes = 0.2;
  double w_color = 0.5;
  double w_topology = 0.4;
  double position_sigma = 0.05;   // share of L that costs 1
  double position_gate = 0.25;    // share of L beyond which no pair is made
  int max_interval_shift = 1;
  double gate = 4.0;              // one-to-one pairs
  double multi_gate = 4.0;        // many-to-one / one-to-many pairs
  // Step 5 weighs the non-position terms by this: a topology change alters
  // μ, area and Up/Down of the nodes it touches, not where they are.
  double multi_other_scale = 0.25;
};

// How a pair was made (for diagnostics and tests).
enum class MatchKind : uint8_t {
  kTerminal = 0,    // step 2
  kPropagated = 1,  // step 3
  kAssigned = 2,    // step 4
  kManyToOne = 3,   // step 5, a node of a joined a taken node of b
  kOneToMany = 4,   // step 5, a node of b joined a taken node of a
};

struct MatchPair {
  int a = -1, b = -1;
  double cost = 0;
  MatchKind kind = MatchKind::kAssigned;
};

struct LevelMatch {
  std::vector<MatchPair> pairs;
  std::vector<std::vector<int>> a_to_b;  // #nodes of a at this level -> matched nodes of b
  std::vector<std::vector<int>> b_to_a;  // #nodes of b at this level -> matched nodes of a
  // The one-to-one partner (steps 2-4), -1 if none.
  std::vector<int> a_partner;
  std::vector<int> b_partner;
};

struct GraphMatch {
  std::vector<LevelMatch> level;  // level[r], r = 0..min(R_a, R_b)
  const LevelMatch& finest() const { return level.back(); }
};

// `predicted_a` (optional): the positions the finest nodes of `a` are expected
// to have in `b`'s frame (e.g. moved by their velocity); empty = a's own
// positions. Coarser nodes are predicted by the area-weighted mean
// displacement of their children. Both graphs must have the same number of
// levels; deterministic.
GraphMatch MatchGraphs(const ReebGraph& a, const ReebGraph& b, const MatchOptions& options = {},
                       const std::vector<Vec3>& predicted_a = {});

// The cost of pairing node `ia` of `a` with node `ib` of `b` at level r (see
// above), given a's predicted position and the length scale L.
double MatchCost(const ReebGraph& a, const ReebGraph& b, int r, int ia, int ib, const Vec3& predicted_a,
                 double length_scale, const MatchOptions& options);

// Optimal assignment (Hungarian / Kuhn-Munkres, O(n^2 m)) of a dense
// rows x cols cost matrix (row-major); entries >= `forbidden` are never
// chosen. Returns, per row, the assigned column or -1.
std::vector<int> SolveAssignment(const std::vector<double>& cost, int rows, int cols, double forbidden);

}  // namespace amrg

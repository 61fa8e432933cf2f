// Topology matching (include/amrg/matching.h): the assignment solver, the
// matching of a graph with itself and with a rigidly moved copy, the
// coarse-to-fine rule, terminals first, and many-to-one / one-to-many pairs
// on hand-made graphs.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <vector>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/matching.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"

namespace amrg {
namespace {

ReebGraph GraphOf(const Frame& frame, int levels = 4) {
  auto mesh = CleanFrame(frame);
  EXPECT_TRUE(mesh.ok()) << mesh.status().ToString();
  auto mu = ComputeMu(*mesh);
  EXPECT_TRUE(mu.ok()) << mu.status().ToString();
  ReebOptions ro;
  ro.levels = levels;
  auto graph = BuildReebGraph(*mesh, *mu, ro);
  EXPECT_TRUE(graph.ok()) << graph.status().ToString();
  return std::move(graph).value();
}

bool IsOneToOne(MatchKind kind) {
  return kind == MatchKind::kTerminal || kind == MatchKind::kPropagated || kind == MatchKind::kAssigned;
}

// Every one-to-one pair below the root lies inside a matched parent pair
// (Hilaga's rule), unless the parent of a found no match at all.
void ExpectCoarseToFine(const ReebGraph& a, const ReebGraph& b, const GraphMatch& m) {
  for (int r = 1; r < static_cast<int>(m.level.size()); ++r)
    for (const MatchPair& p : m.level[r].pairs) {
      const int pa = a.level[r].nodes[p.a].parent, pb = b.level[r].nodes[p.b].parent;
      const auto& parent_matches = m.level[r - 1].a_to_b[pa];
      if (parent_matches.empty()) continue;
      EXPECT_NE(std::find(parent_matches.begin(), parent_matches.end(), pb), parent_matches.end())
          << "level " << r << ": pair (" << p.a << ", " << p.b << ") outside its parents' match";
    }
}

TEST(SolveAssignment, FindsTheOptimum) {
  // Greedy would take (0,0)=1 and then pay 10; the optimum is 2 + 3 = 5.
  const std::vector<double> cost = {1, 2, 3, 10};
  const auto a = SolveAssignment(cost, 2, 2, 1e9);
  EXPECT_EQ(a, (std::vector<int>{1, 0}));
}

TEST(SolveAssignment, RectangularAndForbidden) {
  const double F = 1e9;
  // 3 rows, 2 columns: row 1 can only take column 0; row 2 nothing.
  const std::vector<double> cost = {1, 2, 0.5, F, F, F};
  const auto a = SolveAssignment(cost, 3, 2, F);
  EXPECT_EQ(a, (std::vector<int>{1, 0, -1}));
  // 1 row, 3 columns.
  const auto b = SolveAssignment({5, 4, 6}, 1, 3, F);
  EXPECT_EQ(b, (std::vector<int>{1}));
  EXPECT_EQ(SolveAssignment({}, 0, 0, F), std::vector<int>{});
}

TEST(MatchGraphs, IdenticalGraphsMatchIdentically) {
  const ReebGraph g = GraphOf(MakeStarFigure(4));
  const GraphMatch m = MatchGraphs(g, g);
  ASSERT_EQ(m.level.size(), g.level.size());
  for (size_t r = 0; r < g.level.size(); ++r) {
    const LevelMatch& lm = m.level[r];
    for (size_t i = 0; i < g.level[r].nodes.size(); ++i) {
      EXPECT_EQ(lm.a_partner[i], static_cast<int>(i)) << "level " << r << " node " << i;
      EXPECT_EQ(lm.a_to_b[i], std::vector<int>{static_cast<int>(i)}) << "level " << r << " node " << i;
    }
    for (const MatchPair& p : lm.pairs) EXPECT_TRUE(IsOneToOne(p.kind));
  }
  ExpectCoarseToFine(g, g, m);
}

TEST(MatchGraphs, TerminalsFirstAndOnlyWithTerminals) {
  const ReebGraph g = GraphOf(MakeStarFigure(4));
  const GraphMatch m = MatchGraphs(g, g);
  const auto& fine = g.finest().nodes;
  int terminals = 0;
  for (const MatchPair& p : m.finest().pairs) {
    const bool ta = fine[p.a].up_e || fine[p.a].down_e;
    if (p.kind == MatchKind::kTerminal) {
      EXPECT_TRUE(ta);
    }
    terminals += p.kind == MatchKind::kTerminal;
  }
  // The star has five appendages (maxima) and a centre (minimum).
  EXPECT_GE(terminals, 6);
}

TEST(MatchGraphs, RigidlyMovedCopy) {
  Frame frame = MakeStarFigure(4);
  const ReebGraph a = GraphOf(frame);
  const Mat3 R = Eigen::AngleAxisd(0.6, Vec3(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  const Vec3 t(0.4, -0.2, 0.7);
  TransformPositions(frame, R, t, 1.0);
  const ReebGraph b = GraphOf(frame);
  // μ is rigid-motion invariant: the moved copy has the same graph.
  ASSERT_EQ(a.finest().nodes.size(), b.finest().nodes.size());
  std::vector<Vec3> predicted;
  for (const ReebNode& n : a.finest().nodes) predicted.push_back(R * n.position + t);
  const GraphMatch m = MatchGraphs(a, b, {}, predicted);
  double diag = 0;
  for (const ReebNode& n : b.finest().nodes)
    for (const ReebNode& o : b.finest().nodes) diag = std::max(diag, (n.position - o.position).norm());
  const LevelMatch& fm = m.finest();
  for (size_t i = 0; i < a.finest().nodes.size(); ++i) {
    ASSERT_GE(fm.a_partner[i], 0) << "node " << i << " unmatched";
    const Vec3 moved = predicted[i];
    EXPECT_LT((moved - b.finest().nodes[fm.a_partner[i]].position).norm(), 0.02 * diag) << "node " << i;
    EXPECT_EQ(a.finest().nodes[i].interval, b.finest().nodes[fm.a_partner[i]].interval);
  }
  ExpectCoarseToFine(a, b, m);
}

// Hand-made graphs with R = 2 (intervals 0..3 at the finest level): the
// coarser levels group intervals by pairs, one node per connected group.
struct Node {
  int interval;
  Vec3 position;
  double area;
  std::vector<int> neighbors;
};

ReebGraph MakeGraph(const std::vector<Node>& fine_nodes) {
  ReebGraph g;
  g.levels = 2;
  g.level.resize(3);
  g.total_area = 1;
  auto& fine = g.level[2];
  fine.r = 2;
  for (const Node& n : fine_nodes) {
    ReebNode rn;
    rn.interval = n.interval;
    rn.area = n.area;
    rn.position = n.position;
    rn.mu_min = n.interval * 0.25;
    rn.mu_max = rn.mu_min + 0.25;
    rn.extent = Vec3(0.1, 0.05, 0.05);
    rn.neighbors = n.neighbors;
    for (int m : n.neighbors) {
      if (fine_nodes[m].interval > n.interval) ++rn.up_n;
      if (fine_nodes[m].interval < n.interval) ++rn.down_n;
    }
    if (rn.up_n == 0) rn.up_e = 1;
    else if (rn.down_n == 0) rn.down_e = 1;
    if (rn.up_e || rn.down_e) rn.up_n = rn.down_n = 0;
    fine.nodes.push_back(rn);
  }
  for (int r = 1; r >= 0; --r) {
    const auto& child = g.level[r + 1].nodes;
    // Union-find over children of the same coarse interval.
    std::vector<int> group(child.size());
    std::iota(group.begin(), group.end(), 0);
    std::function<int(int)> find = [&](int x) { return group[x] == x ? x : group[x] = find(group[x]); };
    for (size_t i = 0; i < child.size(); ++i)
      for (int m : child[i].neighbors)
        if ((child[i].interval >> 1) == (child[m].interval >> 1)) group[find(static_cast<int>(i))] = find(m);
    std::vector<int> id(child.size(), -1);
    auto& coarse = g.level[r];
    coarse.r = r;
    for (size_t i = 0; i < child.size(); ++i) {
      const int root = find(static_cast<int>(i));
      if (id[root] < 0) {
        id[root] = static_cast<int>(coarse.nodes.size());
        coarse.nodes.emplace_back();
        coarse.nodes.back().interval = child[i].interval >> 1;
      }
      ReebNode& p = coarse.nodes[id[root]];
      g.level[r + 1].nodes[i].parent = id[root];
      p.children.push_back(static_cast<int>(i));
      p.position = (p.position * p.area + child[i].position * child[i].area) / (p.area + child[i].area);
      p.area += child[i].area;
      p.mu_min = p.children.size() == 1 ? child[i].mu_min : std::min(p.mu_min, child[i].mu_min);
      p.mu_max = std::max(p.mu_max, child[i].mu_max);
      p.up_n += child[i].up_n, p.down_n += child[i].down_n, p.up_e += child[i].up_e, p.down_e += child[i].down_e;
    }
    for (size_t i = 0; i < child.size(); ++i)
      for (int m : child[i].neighbors) {
        const int a = id[find(static_cast<int>(i))], b = id[find(m)];
        auto& list = coarse.nodes[a].neighbors;
        if (a != b && std::find(list.begin(), list.end(), b) == list.end()) list.push_back(b);
      }
  }
  return g;
}

// A "Y": a trunk (intervals 0, 1) that forks into two branches (2, 3).
std::vector<Node> YNodes(double spread) {
  return {{0, Vec3(0, 0, 0), 0.3, {1}},
          {1, Vec3(0, 1, 0), 0.2, {0, 2, 4}},
          {2, Vec3(-spread, 2, 0), 0.1, {1, 3}},
          {3, Vec3(-spread, 3, 0), 0.1, {2}},
          {2, Vec3(spread, 2, 0), 0.1, {1, 5}},
          {3, Vec3(spread, 3, 0), 0.1, {4}}};
}

TEST(MatchGraphs, BranchesKeepTheirLabels) {
  // Same Y, node order of b shuffled: the left branch must match the left.
  const ReebGraph a = MakeGraph(YNodes(1.0));
  const auto y = YNodes(1.0);
  const std::vector<int> order = {0, 1, 4, 5, 2, 3};  // b's node i is a's node order[i]
  std::vector<Node> shuffled(y.size());
  std::vector<int> where(y.size());
  for (size_t i = 0; i < order.size(); ++i) where[order[i]] = static_cast<int>(i);
  for (size_t i = 0; i < order.size(); ++i) {
    shuffled[i] = y[order[i]];
    for (int& m : shuffled[i].neighbors) m = where[m];
  }
  const ReebGraph b = MakeGraph(shuffled);
  const GraphMatch m = MatchGraphs(a, b);
  for (size_t i = 0; i < y.size(); ++i) EXPECT_EQ(m.finest().a_partner[i], where[i]) << "node " << i;
  ExpectCoarseToFine(a, b, m);
}

TEST(MatchGraphs, TopologyChangeManyToOne) {
  // Frame t: a Y. Frame t+1: the two branch tips touched and merged into one
  // node (a loop closed, two terminals gone): both tips of a must map to it.
  const ReebGraph a = MakeGraph(YNodes(0.3));
  std::vector<Node> merged = {{0, Vec3(0, 0, 0), 0.3, {1}},
                              {1, Vec3(0, 1, 0), 0.2, {0, 2, 3}},
                              {2, Vec3(-0.3, 2, 0), 0.1, {1, 4}},
                              {2, Vec3(0.3, 2, 0), 0.1, {1, 4}},
                              {3, Vec3(0, 3, 0), 0.2, {2, 3}}};
  const ReebGraph b = MakeGraph(merged);
  const GraphMatch m = MatchGraphs(a, b);
  const LevelMatch& fm = m.finest();
  EXPECT_EQ(fm.a_to_b[3], std::vector<int>{4});
  EXPECT_EQ(fm.a_to_b[5], std::vector<int>{4});
  EXPECT_EQ(fm.b_to_a[4].size(), 2u);
  int many = 0;
  for (const MatchPair& p : fm.pairs) many += p.kind == MatchKind::kManyToOne;
  EXPECT_EQ(many, 1);
  // And back: the merged node splits again (one-to-many).
  const GraphMatch back = MatchGraphs(b, a);
  EXPECT_EQ(back.finest().a_to_b[4].size(), 2u);
  for (size_t j = 0; j < a.finest().nodes.size(); ++j) EXPECT_FALSE(back.finest().b_to_a[j].empty()) << j;
}

TEST(MatchGraphs, FarNodesStayUnmatched) {
  const ReebGraph a = MakeGraph(YNodes(1.0));
  auto far = YNodes(1.0);
  for (Node& n : far) n.position += Vec3(100, 0, 0);
  const ReebGraph b = MakeGraph(far);
  const GraphMatch m = MatchGraphs(a, b);
  for (const auto& list : m.finest().a_to_b) EXPECT_TRUE(list.empty());
}

}  // namespace
}  // namespace amrg

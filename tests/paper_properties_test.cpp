// Properties of μ and the aMRG that the paper (§3.2) and Hilaga et al. state.
// Each test would fail if μ, the slicing, the coarsening or the attribute
// rules were wrong.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numeric>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"

namespace amrg {
namespace {

struct Analysed {
  CleanMesh mesh;
  MuField mu;
  ReebGraph graph;
};

Analysed Analyse(const Frame& frame, int levels, int base_points = 32, int threads = 0) {
  Analysed a;
  auto clean = CleanFrame(frame);
  EXPECT_TRUE(clean.ok()) << clean.status().ToString();
  a.mesh = std::move(clean).value();
  MuOptions mo;
  mo.base_points = base_points;
  mo.threads = threads;
  auto mu = ComputeMu(a.mesh, mo);
  EXPECT_TRUE(mu.ok()) << mu.status().ToString();
  a.mu = std::move(mu).value();
  ReebOptions ro;
  ro.levels = levels;
  auto graph = BuildReebGraph(a.mesh, a.mu, ro);
  EXPECT_TRUE(graph.ok()) << graph.status().ToString();
  a.graph = std::move(graph).value();
  return a;
}

const ReebNode& Root(const ReebGraph& g) {
  EXPECT_EQ(g.level[0].nodes.size(), 1u);
  return g.level[0].nodes[0];
}

// Structural invariants every graph must satisfy.
void ExpectWellFormed(const ReebGraph& g) {
  for (int r = 0; r <= g.levels; ++r) {
    double area = 0;
    for (const ReebNode& n : g.level[r].nodes) area += n.area;
    EXPECT_NEAR(area, 1.0, 1e-9) << "node areas must sum to the total at level " << r;
    for (size_t i = 0; i < g.level[r].nodes.size(); ++i) {
      const ReebNode& n = g.level[r].nodes[i];
      EXPECT_GE(n.interval, 0);
      EXPECT_LT(n.interval, 1 << r);
      EXPECT_LE(n.mu_min, n.mu_max);
      if (r == 0) EXPECT_EQ(n.parent, -1);
      else {
        ASSERT_GE(n.parent, 0);
        const auto& siblings = g.level[r - 1].nodes[n.parent].children;
        EXPECT_NE(std::find(siblings.begin(), siblings.end(), static_cast<int>(i)), siblings.end());
        EXPECT_EQ(g.level[r - 1].nodes[n.parent].interval, n.interval >> 1);
      }
      for (int m : n.neighbors) {
        const auto& back = g.level[r].nodes[m].neighbors;
        EXPECT_TRUE(std::binary_search(back.begin(), back.end(), static_cast<int>(i))) << "edges are symmetric";
        EXPECT_NE(g.level[r].nodes[m].interval, n.interval) << "edges join different intervals";
      }
    }
  }
}

// Paper §3.2: #edges at R >= max(Up_N + Down_E, Down_N + Up_E) at the root.
void ExpectEdgeBound(const ReebGraph& g) {
  const ReebNode& root = Root(g);
  const size_t edges = g.edge_count(g.levels);
  EXPECT_GE(edges, static_cast<size_t>(std::max(root.up_n + root.down_e, root.down_n + root.up_e)));
}

TEST(PaperProperties, DeformedCubeAtR5HasEightMaximaAndSixMinima) {
  const Analysed a = Analyse(MakeCube(40), 5);
  ExpectWellFormed(a.graph);
  ExpectEdgeBound(a.graph);
  const ReebNode& root = Root(a.graph);
  EXPECT_EQ(root.up_e, 8) << "one maximal terminal per cube corner";
  EXPECT_EQ(root.down_e, 6) << "one minimal terminal per cube face";
}

TEST(PaperProperties, ElongatedCylinderIsOneBranch) {
  // Length 5 = 5 diameters.
  const Analysed a = Analyse(MakeCylinder(0.5, 5.0, 48, 120), 4);
  ExpectWellFormed(a.graph);
  ExpectEdgeBound(a.graph);
  const ReebNode& root = Root(a.graph);
  EXPECT_EQ(root.up_e, 2);
  EXPECT_EQ(root.down_e, 1);
  EXPECT_EQ(root.up_n, root.down_n);
}

TEST(PaperProperties, SphereHasFewNodesEvenAtR5) {
  const Analysed sphere = Analyse(MakeIcosphere(5), 5);
  const Analysed cube = Analyse(MakeCube(40), 5);
  ExpectWellFormed(sphere.graph);
  ExpectEdgeBound(sphere.graph);
  for (int r = 0; r <= 5; ++r) {
    // A chain through every interval already needs 2^r nodes; "few" means
    // close to that, and far below a polyhedron's count at the same level.
    EXPECT_LE(sphere.graph.level[r].nodes.size(), 2u << r) << "level " << r;
  }
  EXPECT_LT(sphere.graph.finest().nodes.size(), cube.graph.finest().nodes.size() / 2);
}

TEST(PaperProperties, StarFigureHasFiveMaximalTerminalsAndMoreUpThanDown) {
  const Analysed a = Analyse(MakeStarFigure(5), 4);
  ExpectWellFormed(a.graph);
  ExpectEdgeBound(a.graph);
  const ReebNode& root = Root(a.graph);
  EXPECT_EQ(root.up_e, 5) << "head, two hands, two feet";
  EXPECT_GT(root.up_n, root.down_n);
  // The five maxima are the five appendage tips, one per tip.
  const Vec3 tips[] = {Vec3(0, 1, 0), Vec3(1, 0.35, 0).normalized(), Vec3(-1, 0.3, 0.05).normalized(),
                       Vec3(0.35, -1, 0.05).normalized(), Vec3(-0.3, -1, -0.05).normalized()};
  for (const Vec3& tip : tips) {
    int best = -1;
    double best_dot = -2;
    for (size_t i = 0; i < a.graph.finest().nodes.size(); ++i) {
      const ReebNode& n = a.graph.finest().nodes[i];
      if (!n.up_e) continue;
      const double d = n.position.normalized().dot(tip);
      if (d > best_dot) best_dot = d, best = static_cast<int>(i);
    }
    ASSERT_GE(best, 0);
    EXPECT_GT(best_dot, 0.97) << "a maximal terminal lies at each tip";
  }
}

TEST(PaperProperties, MuIsInvariantToRigidMotionAndUniformScale) {
  // The figure has no mirror symmetry: on a symmetric mesh, farthest-point
  // ties between mirror vertices could break either way after rotation.
  const Frame base = MakeStarFigure(4);
  Frame moved = base;
  const Mat3 rotation = Eigen::AngleAxisd(0.7, Vec3(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  TransformPositions(moved, rotation, Vec3(3.0, -2.0, 7.5), 2.5);
  const Analysed a = Analyse(base, 4), b = Analyse(moved, 4);
  ASSERT_EQ(a.mu.mu.size(), b.mu.mu.size());
  EXPECT_EQ(a.mu.base_points, b.mu.base_points) << "base points move with the mesh";
  double worst = 0;
  for (size_t v = 0; v < a.mu.mu.size(); ++v) worst = std::max(worst, std::abs(a.mu.mu[v] - b.mu.mu[v]));
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(a.graph.finest().nodes.size(), b.graph.finest().nodes.size());
}

TEST(PaperProperties, MuIsNearlyUnchangedByRemeshing) {
  // Icosphere subdivisions nest: the vertices of level 4 are the first
  // vertices of level 5 at the same positions, so μ can be compared there.
  // Bound: mean |Δμ_N| <= 0.02 and max <= 0.06 (Dijkstra's metrication error
  // changes with the tessellation; normalisation cancels most of it).
  const Analysed coarse = Analyse(MakeStarFigure(4), 4), fine = Analyse(MakeStarFigure(5), 4);
  const size_t shared = coarse.mesh.positions.size();
  double sum = 0, worst = 0;
  size_t compared = 0;
  for (size_t fv = 0; fv < shared; ++fv) {
    const uint32_t wc = coarse.mesh.frame_to_welded[fv];
    const uint32_t wf = fine.mesh.frame_to_welded[fv];
    ASSERT_LT((coarse.mesh.positions[wc] - fine.mesh.positions[wf]).norm(), 1e-12);
    const double d = std::abs(coarse.mu.mu[wc] - fine.mu.mu[wf]);
    sum += d, worst = std::max(worst, d), ++compared;
  }
  EXPECT_LT(sum / compared, 0.02);
  EXPECT_LT(worst, 0.06);
}

TEST(PaperProperties, MuIsIdenticalForOneAndTwoThreads) {
  const Frame frame = MakeStarFigure(4);
  const Analysed one = Analyse(frame, 4, 32, 1), two = Analyse(frame, 4, 32, 2);
  ASSERT_EQ(one.mu.mu_raw.size(), two.mu.mu_raw.size());
  for (size_t v = 0; v < one.mu.mu_raw.size(); ++v) ASSERT_EQ(one.mu.mu_raw[v], two.mu.mu_raw[v]);
}

TEST(PaperProperties, CoarserLevelsSumChildAttributes) {
  const Analysed a = Analyse(MakeStarFigure(4), 4);
  for (int r = 0; r < a.graph.levels; ++r) {
    for (const ReebNode& n : a.graph.level[r].nodes) {
      int up_n = 0, down_n = 0, up_e = 0, down_e = 0;
      double area = 0;
      for (int c : n.children) {
        const ReebNode& child = a.graph.level[r + 1].nodes[c];
        up_n += child.up_n, down_n += child.down_n, up_e += child.up_e, down_e += child.down_e;
        area += child.area;
      }
      EXPECT_EQ(n.up_n, up_n);
      EXPECT_EQ(n.down_n, down_n);
      EXPECT_EQ(n.up_e, up_e);
      EXPECT_EQ(n.down_e, down_e);
      EXPECT_NEAR(n.area, area, 1e-12);
    }
  }
}

TEST(PaperProperties, EveryVertexBelongsToANodeOfItsInterval) {
  const Analysed a = Analyse(MakeStarFigure(4), 4);
  const int n = 1 << a.graph.levels;
  for (size_t v = 0; v < a.mesh.positions.size(); ++v) {
    const uint32_t node = a.graph.vertex_node[v];
    ASSERT_NE(node, kInvalidIndex);
    const ReebNode& rn = a.graph.finest().nodes[node];
    EXPECT_GE(a.mu.mu[v], rn.mu_min - 1.0 / n - 1e-12);
    EXPECT_LE(a.mu.mu[v], rn.mu_max + 1e-12);
  }
}

// μ's proxy (geodesic.h) against the full edge graph with its shortcuts:
// the normalised fields agree within the bound the remeshing test allows,
// and the graphs keep their terminals. Would fail if the carry-back or the
// clusters' joins were wrong (a missing join makes detours, a wrong seed
// shifts whole regions).
void ExpectProxyCloseToFullGraph(const Frame& frame, const char* name) {
  auto clean = CleanFrame(frame);
  ASSERT_TRUE(clean.ok()) << clean.status().ToString();
  MuOptions proxy, full;
  proxy.proxy_min_vertices_per_base_point = 0;
  full.proxy_min_vertices_per_base_point = std::numeric_limits<int>::max();
  auto a = ComputeMu(*clean, proxy), b = ComputeMu(*clean, full);
  ASSERT_TRUE(a.ok() && b.ok());
  double sum = 0, worst = 0;
  for (size_t v = 0; v < a->mu.size(); ++v) {
    const double d = std::abs(a->mu[v] - b->mu[v]);
    sum += d, worst = std::max(worst, d);
  }
  const double mean = sum / a->mu.size();
  std::printf("[ proxy ] %-12s %zu vertices: mean |dmu| %.4f worst %.4f\n", name, a->mu.size(), mean, worst);
  EXPECT_LT(mean, 0.02) << name;
  EXPECT_LT(worst, 0.06) << name;
  ReebOptions ro;
  ro.levels = 4;
  auto ga = BuildReebGraph(*clean, *a, ro), gb = BuildReebGraph(*clean, *b, ro);
  ASSERT_TRUE(ga.ok() && gb.ok());
  EXPECT_EQ(ga->level[0].nodes[0].up_e, gb->level[0].nodes[0].up_e) << name << ": maximal terminals";
}

// The proxy's structure: a cluster is its seed and some of the seed's
// neighbours, base points seed their own clusters, the nodes are a few times
// fewer than the vertices, and every vertex reaches its own node at the
// distance to its seed.
TEST(MuProxy, ClustersAreASeedAndItsNeighbours) {
  auto clean = CleanFrame(MakeStarFigure(5));
  ASSERT_TRUE(clean.ok());
  const CleanMesh& mesh = *clean;
  const EdgeGraph edges = BuildMeshEdgeGraph(mesh);
  // The last is a neighbour of the first (as a small component's base
  // points can be): each still seeds its own node.
  ASSERT_GT(edges.offsets[8], edges.offsets[7]);
  const std::vector<uint32_t> base_points = {7, 500, 9000, edges.targets[edges.offsets[7]]};
  const MuProxy proxy = BuildMuProxy(mesh, edges, base_points);
  const size_t n = mesh.positions.size(), m = proxy.seed.size();
  std::printf("[ proxy ] %zu vertices, %zu nodes, %zu joins\n", n, m, proxy.graph.targets.size() / 2);
  EXPECT_GT(m, n / 6);
  EXPECT_LT(m, n / 2);
  for (size_t i = 0; i < base_points.size(); ++i) {
    EXPECT_EQ(proxy.cluster[base_points[i]], i) << "base point " << i << " seeds node " << i;
    EXPECT_EQ(proxy.seed[i], base_points[i]);
  }
  for (uint32_t v = 0; v < n; ++v) {
    const uint32_t s = proxy.seed[proxy.cluster[v]];
    const bool neighbour =
        std::find(edges.targets.begin() + edges.offsets[v], edges.targets.begin() + edges.offsets[v + 1], s) !=
        edges.targets.begin() + edges.offsets[v + 1];
    ASSERT_TRUE(s == v || neighbour) << "vertex " << v << " is not next to its seed";
    ASSERT_GT(proxy.reach_offsets[v + 1], proxy.reach_offsets[v]);
    EXPECT_EQ(proxy.reach_nodes[proxy.reach_offsets[v]], proxy.cluster[v]);
    EXPECT_DOUBLE_EQ(proxy.reach_lengths[proxy.reach_offsets[v]], (mesh.positions[v] - mesh.positions[s]).norm());
  }
  // One connected shape, one connected proxy.
  std::vector<double> d;
  DijkstraDistances(proxy.graph, 0, d);
  for (size_t node = 0; node < m; ++node) ASSERT_TRUE(std::isfinite(d[node])) << "node " << node;
}

// The multi-source sweeps give Dijkstra's distances to the bit: on the
// star's proxy and full edge graph (with its shortcuts), on each shared
// sequence's proxy, in μ's order, in id order and in a scrambled order;
// and on a chain visited in an order that advances one node a sweep, past
// the sweeps' limit, where Dijkstra per source takes over.
void ExpectSweptDistancesAreDijkstras(const EdgeGraph& graph, const std::vector<uint32_t>& sources,
                                      const std::vector<uint32_t>& order, const char* what) {
  const std::vector<double> swept = MultiSourceDistances(graph, sources, order);
  const size_t m = graph.offsets.size() - 1, S = sources.size();
  ASSERT_EQ(swept.size(), m * S) << what;
  std::vector<double> d;
  size_t differing = 0;
  for (size_t s = 0; s < S; ++s) {
    DijkstraDistances(graph, sources[s], d);
    for (size_t node = 0; node < m; ++node)
      differing += std::memcmp(&d[node], &swept[node * S + s], sizeof(double)) != 0;
  }
  EXPECT_EQ(differing, 0u) << what << ": distances not Dijkstra's bits";
}

TEST(MuProxy, SweptDistancesAreDijkstras) {
  std::vector<Frame> frames = {MakeStarFigure(5)};
  for (const char* sequence : {"samba", "samba_tvm", "cesiumman_walk_tvm"}) {
    const std::string path = std::string(AMRG_SHARED_DATA_DIR) + "/" + sequence + "/frame_0000.obj.gz";
    if (!std::filesystem::exists(path)) continue;
    auto frame = ReadFrame(path);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    frames.push_back(std::move(frame).value());
  }
  for (const Frame& frame : frames) {
    auto clean = CleanFrame(frame);
    ASSERT_TRUE(clean.ok());
    auto mu = ComputeMu(*clean);
    ASSERT_TRUE(mu.ok());
    const EdgeGraph edges = BuildMeshEdgeGraph(*clean);
    const MuProxy proxy = BuildMuProxy(*clean, edges, mu->base_points);
    std::vector<uint32_t> sources;
    for (uint32_t b : mu->base_points) sources.push_back(proxy.cluster[b]);
    std::vector<uint32_t> ids(proxy.seed.size());
    std::iota(ids.begin(), ids.end(), 0u);
    std::vector<uint32_t> by_height = ids, scrambled = ids;
    std::sort(by_height.begin(), by_height.end(), [&](uint32_t a, uint32_t b) {
      return clean->positions[proxy.seed[a]].y() < clean->positions[proxy.seed[b]].y();
    });
    for (size_t i = 0; i < scrambled.size(); ++i) std::swap(scrambled[i], scrambled[(i * 7919) % scrambled.size()]);
    ExpectSweptDistancesAreDijkstras(proxy.graph, sources, by_height, "proxy, by height");
    ExpectSweptDistancesAreDijkstras(proxy.graph, sources, ids, "proxy, id order");
    ExpectSweptDistancesAreDijkstras(proxy.graph, sources, scrambled, "proxy, scrambled");
    if (frame.vertex_count() < 5000) {
      const EdgeGraph full = BuildEdgeGraph(*clean);
      std::vector<uint32_t> all(full.offsets.size() - 1);
      std::iota(all.begin(), all.end(), 0u);
      ExpectSweptDistancesAreDijkstras(full, mu->base_points, all, "full graph with shortcuts");
    }
  }
  // A chain 0-1-...-199 from node 0, visited evens then odds: a sweep
  // settles about two more nodes, so the limit is reached and Dijkstra runs.
  EdgeGraph chain;
  const uint32_t n = 200;
  chain.offsets.push_back(0);
  for (uint32_t v = 0; v < n; ++v) {
    if (v > 0) chain.targets.push_back(v - 1), chain.lengths.push_back(0.1 * (v % 3 + 1));
    if (v + 1 < n) chain.targets.push_back(v + 1), chain.lengths.push_back(0.1 * ((v + 1) % 3 + 1));
    chain.offsets.push_back(static_cast<uint32_t>(chain.targets.size()));
  }
  std::vector<uint32_t> interleaved;
  for (uint32_t v = 0; v < n; v += 2) interleaved.push_back(v);
  for (uint32_t v = 1; v < n; v += 2) interleaved.push_back(v);
  ExpectSweptDistancesAreDijkstras(chain, {0, 199, 77}, interleaved, "interleaved chain");
}

TEST(MuProxy, IsCloseToTheFullGraph) {
  ExpectProxyCloseToFullGraph(MakeStarFigure(5), "star_fine");
  for (const char* sequence : {"samba", "samba_tvm", "cesiumman_walk", "cesiumman_walk_tvm"}) {
    const std::string path = std::string(AMRG_SHARED_DATA_DIR) + "/" + sequence + "/frame_0000.obj.gz";
    if (!std::filesystem::exists(path)) continue;
    auto frame = ReadFrame(path);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    ExpectProxyCloseToFullGraph(*frame, sequence);
  }
}

// ---- Real captured data (skips when ../shared/data is absent).

std::string SharedFrame(const std::string& sequence) {
  const std::string path = std::string(AMRG_SHARED_DATA_DIR) + "/" + sequence + "/frame_0000.obj.gz";
  return std::filesystem::exists(path) ? path : std::string();
}

TEST(PaperPropertiesOnCapture, SambaHeadAndFeetAreMaximalTerminalsInBothMeshings) {
  const std::string consistent = SharedFrame("samba"), remeshed = SharedFrame("samba_tvm");
  if (consistent.empty() || remeshed.empty()) GTEST_SKIP() << "../shared/data not present";
  size_t counts[2];
  int i = 0;
  for (const std::string& path : {consistent, remeshed}) {
    auto frame = ReadFrame(path);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    const Analysed a = Analyse(*frame, 4);
    ExpectWellFormed(a.graph);
    const auto& nodes = a.graph.finest().nodes;
    // Head: a maximal terminal within 10 cm of the top. Feet: two maximal
    // terminals within 10 cm of the floor (the toe tips: the lowest vertex is
    // the heel, ~20 cm from the toe), at least 15 cm apart.
    double top = -1e300, floor = 1e300;
    for (const Vec3& p : a.mesh.positions) top = std::max(top, p.y()), floor = std::min(floor, p.y());
    int head = 0;
    std::vector<Vec3> feet;
    for (const ReebNode& n : nodes) {
      if (n.up_e != 1) continue;
      if (n.position.y() > top - 0.10) ++head;
      if (n.position.y() < floor + 0.10) feet.push_back(n.position);
    }
    EXPECT_EQ(head, 1) << path << ": head";
    ASSERT_EQ(feet.size(), 2u) << path << ": feet";
    EXPECT_GT((feet[0] - feet[1]).norm(), 0.15) << path << ": two distinct feet";
    // The hands touch the dress in this pose; they still end in maximal
    // terminals (5 in all: head, two feet, two hands).
    EXPECT_EQ(a.graph.level[0].nodes[0].up_e, 5) << path;
    counts[i++] = nodes.size();
  }
  const double ratio = static_cast<double>(std::max(counts[0], counts[1])) / std::min(counts[0], counts[1]);
  EXPECT_LE(ratio, 1.2) << "node counts " << counts[0] << " vs " << counts[1];
}

}  // namespace
}  // namespace amrg

// Stage 6: both reconstructions on a synthetic segment with known motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/reconstruct.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"
#include "amrg/synth.h"

namespace amrg {
namespace {

// A segment on the star figure whose node tracks follow `motion`.
EncodedSegment SegmentWithMotion(const std::function<Vec3(const Vec3&, uint32_t)>& motion, uint32_t frames) {
  EncodedSegment s;
  s.base_mesh.mesh = MakeStarFigure(4);
  const Frame& base = s.base_mesh.mesh;
  auto mesh = CleanFrame(base);
  auto mu = ComputeMu(*mesh, {});
  auto graph = BuildReebGraph(*mesh, *mu, {});
  const auto& nodes = graph->finest().nodes;
  s.graph.nodes.resize(nodes.size());
  for (size_t k = 0; k < nodes.size(); ++k) {
    s.graph.nodes[k].level = static_cast<uint8_t>(graph->levels);
    s.graph.nodes[k].interval = static_cast<uint32_t>(nodes[k].interval);
    for (int j : nodes[k].neighbors)
      if (nodes[j].interval < nodes[k].interval) s.graph.nodes[k].lower_neighbors.push_back(j);
  }
  s.graph.vertex_node.resize(base.positions.size());
  for (size_t v = 0; v < base.positions.size(); ++v) s.graph.vertex_node[v] = graph->vertex_node[mesh->frame_to_welded[v]];
  s.tracks.node_count = static_cast<uint32_t>(nodes.size());
  s.tracks.frame_count = frames;
  s.tracks.step = 1e-4;
  for (uint32_t t = 0; t < frames; ++t)
    for (const ReebNode& n : nodes) {
      s.tracks.positions.push_back(motion(n.position, t));
      s.tracks.status.push_back(TrackStatus::kMatched);
    }
  s.frame_count = frames;
  auto binding = ComputeSkinBinding(base, s.graph.vertex_node, s.tracks.node_count);
  EXPECT_TRUE(binding.ok()) << binding.status().ToString();
  s.binding = std::move(binding).value();
  return s;
}

TEST(Reconstruct, BaseFrameIsReproducedExactlyByBothMethods) {
  const EncodedSegment s = SegmentWithMotion([](const Vec3& p, uint32_t t) -> Vec3 { return p + Vec3(0.1 * t, 0, 0); }, 3);
  for (ReconstructMethod method : {ReconstructMethod::kSkin, ReconstructMethod::kPaper}) {
    std::vector<Vec3> out;
    ASSERT_TRUE(Reconstruct(s, 0, method, out).ok());
    for (size_t v = 0; v < out.size(); ++v) ASSERT_LT((out[v] - s.base_mesh.mesh.positions[v]).norm(), 1e-12);
  }
}

TEST(Reconstruct, TranslationOfAllNodesTranslatesTheMesh) {
  const Vec3 d(0.3, -0.2, 0.5);
  const EncodedSegment s = SegmentWithMotion([&](const Vec3& p, uint32_t t) -> Vec3 { return p + double(t) * d; }, 2);
  for (ReconstructMethod method : {ReconstructMethod::kSkin, ReconstructMethod::kPaper}) {
    std::vector<Vec3> out;
    ASSERT_TRUE(Reconstruct(s, 1, method, out).ok());
    for (size_t v = 0; v < out.size(); ++v)
      ASSERT_LT((out[v] - (s.base_mesh.mesh.positions[v] + d)).norm(), 1e-9);
  }
}

TEST(Reconstruct, RigidRotationIsFollowedClosely) {
  const Mat3 R = Eigen::AngleAxisd(0.5, Vec3(0.2, 1, 0.1).normalized()).toRotationMatrix();
  const EncodedSegment s = SegmentWithMotion([&](const Vec3& p, uint32_t t) -> Vec3 { return t ? Vec3(R * p) : p; }, 2);
  std::vector<Vec3> out;
  ASSERT_TRUE(Reconstruct(s, 1, ReconstructMethod::kSkin, out).ok());
  double worst = 0, sum = 0;
  for (size_t v = 0; v < out.size(); ++v) {
    const double e = (out[v] - R * s.base_mesh.mesh.positions[v]).norm();
    worst = std::max(worst, e), sum += e;
  }
  // The figure spans ~6 units. Node positions alone cannot tell the twist of
  // a limb about its own axis (its nodes are collinear), so limbs that the
  // 29° rotation twists lag behind: bounded, not exact.
  EXPECT_LT(sum / out.size(), 0.01 * 6.0);
  EXPECT_LT(worst, 0.07 * 6.0);
  RecordProperty("mean_error", std::to_string(sum / out.size()));
}

TEST(Reconstruct, SkinWeightsSumToOneAndNeighboursBlend) {
  const EncodedSegment s = SegmentWithMotion([](const Vec3& p, uint32_t) -> Vec3 { return p; }, 1);
  size_t blended = 0;
  for (const auto& influences : s.binding.vertices) {
    int sum = 0, used = 0;
    for (const SkinInfluence& in : influences) sum += in.weight, used += in.weight > 0;
    ASSERT_EQ(sum, s.binding.weight_one);
    blended += used > 1;
  }
  EXPECT_GT(blended, s.binding.vertices.size() / 4) << "weights spread across node borders";
}

// A still segment's binding (one node) skips the diffusion; with a second
// node that no vertex belongs to, the diffusion runs and must give the same.
TEST(Reconstruct, OneNodeBindingIsTheDiffusionsAndWeighsEveryVertexFully) {
  const Frame figure = MakeStarFigure(3);
  std::vector<uint32_t> vertex_node(figure.positions.size(), 0);
  vertex_node[0] = kInvalidIndex;  // outside the graph: takes the nearest vertex's weights
  auto one = ComputeSkinBinding(figure, vertex_node, 1);
  auto two = ComputeSkinBinding(figure, vertex_node, 2);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  ASSERT_TRUE(two.ok()) << two.status().ToString();
  ASSERT_EQ(one->vertices.size(), figure.positions.size());
  ASSERT_EQ(two->vertices.size(), figure.positions.size());
  for (size_t v = 0; v < figure.positions.size(); ++v) {
    for (int i = 0; i < SkinBinding::kMaxInfluences; ++i) {
      ASSERT_EQ(one->vertices[v][i].node, two->vertices[v][i].node) << v;
      ASSERT_EQ(one->vertices[v][i].weight, two->vertices[v][i].weight) << v;
    }
    ASSERT_EQ(one->vertices[v][0].weight, one->weight_one) << v;
  }
}

// The binding as docs/FORMAT.md defines it, written the plain way: a dense
// W x M array, the nearest seed by a full scan, one Jacobi step over every
// node at once, the strongest kMaxInfluences by a partial sort. The
// library's grouped, vectorised, grid-searched version must give the same
// binding bit for bit: every decoder derives it.
SkinBinding ReferenceBinding(const Frame& base, const std::vector<uint32_t>& vertex_node, uint32_t node_count,
                             const SkinOptions& options) {
  CleanOptions clean;
  clean.bridge_gap = options.bridge_gap;
  const CleanMesh mesh = CleanFrame(base, clean).value();
  const size_t W = mesh.positions.size(), M = node_count;
  std::vector<double> weight(W * M, 0.0);
  std::vector<bool> seeded(W, false);
  for (size_t v = 0; v < base.positions.size(); ++v) {
    const uint32_t w = mesh.frame_to_welded[v];
    if (w == kInvalidIndex || vertex_node[v] >= M || seeded[w]) continue;
    weight[w * M + vertex_node[v]] = 1.0;
    seeded[w] = true;
  }
  std::vector<uint32_t> seeds;
  for (uint32_t w = 0; w < W; ++w)
    if (seeded[w]) seeds.push_back(w);
  for (uint32_t w = 0; w < W; ++w) {
    if (seeded[w]) continue;
    uint32_t best = seeds[0];
    double best_d = 1e300;
    for (uint32_t s : seeds) {
      const double d = (mesh.positions[s] - mesh.positions[w]).squaredNorm();
      if (d < best_d) best_d = d, best = s;
    }
    std::copy(weight.begin() + best * M, weight.begin() + (best + 1) * M, weight.begin() + w * M);
  }
  std::vector<std::vector<uint32_t>> adj(W);
  double sum_sq = 0;
  size_t edges = 0;
  for (const Triangle& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = t[c], b = t[(c + 1) % 3];
      adj[a].push_back(b);
      adj[b].push_back(a);
      sum_sq += (mesh.positions[a] - mesh.positions[b]).squaredNorm();
      ++edges;
    }
  for (const GapBridge& b : mesh.bridges) adj[b.a].push_back(b.b), adj[b.b].push_back(b.a);
  for (auto& list : adj) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  const double sigma = options.spread * std::sqrt(mesh.total_area / static_cast<double>(M));
  const int steps = std::min(options.max_steps, static_cast<int>(std::lround(2.0 * sigma * sigma / (sum_sq / edges))));
  std::vector<double> next(W * M);
  for (int s = 0; s < steps; ++s) {
    for (size_t v = 0; v < W; ++v) {
      for (size_t j = 0; j < M; ++j) next[v * M + j] = adj[v].empty() ? weight[v * M + j] : 0.5 * weight[v * M + j];
      if (adj[v].empty()) continue;
      const double share = 0.5 / static_cast<double>(adj[v].size());
      for (uint32_t u : adj[v])
        for (size_t j = 0; j < M; ++j) next[v * M + j] += share * weight[u * M + j];
    }
    weight.swap(next);
  }
  SkinBinding binding;
  binding.vertices.resize(base.positions.size());
  std::vector<uint32_t> order(M);
  for (size_t v = 0; v < base.positions.size(); ++v) {
    const uint32_t wv = mesh.frame_to_welded[v];
    if (wv == kInvalidIndex) continue;
    const double* w = &weight[wv * M];
    std::iota(order.begin(), order.end(), 0u);
    const size_t keep = std::min<size_t>(SkinBinding::kMaxInfluences, M);
    std::partial_sort(order.begin(), order.begin() + keep, order.end(),
                      [&](uint32_t a, uint32_t b) { return w[a] != w[b] ? w[a] > w[b] : a < b; });
    double total = 0;
    for (size_t i = 0; i < keep; ++i) total += w[order[i]];
    int used = 0, sum = 0;
    auto& out = binding.vertices[v];
    for (size_t i = 0; i < keep && total > 0; ++i) {
      const int q = static_cast<int>(std::lround(binding.weight_one * w[order[i]] / total));
      if (q <= 0) continue;
      out[used].node = order[i];
      out[used].weight = static_cast<uint16_t>(q);
      sum += q;
      ++used;
    }
    if (used > 0) out[0].weight = static_cast<uint16_t>(out[0].weight + (binding.weight_one - sum));
  }
  return binding;
}

// Node counts below, at and past the influence count and the library's
// group of 8 nodes; vertices outside the graph (nearest-seed starts); a
// figure in pieces joined by gap bridges.
TEST(Reconstruct, SkinBindingIsTheReferenceDiffusionBitForBit) {
  SynthOptions pieces;
  pieces.frames = 1;
  pieces.triangles = 3000;
  pieces.pieces = true;
  pieces.decorations = 6;
  const Frame figure = MakeStarFigure(3);
  const Frame in_pieces = MakeFigureSequence(pieces).value().front();
  struct Case {
    const Frame* mesh;
    uint32_t nodes;
    double bridge_gap;
  };
  for (const Case& c : {Case{&figure, 2, 0}, Case{&figure, 3, 0}, Case{&figure, 8, 0}, Case{&figure, 13, 0},
                        Case{&figure, 21, 0}, Case{&in_pieces, 11, 0}, Case{&in_pieces, 11, kDefaultBridgeGap}}) {
    const Frame& mesh = *c.mesh;
    // Nodes by height bands crossed with sides, so that regions are
    // contiguous and many vertices lie on borders; every 5th vertex out.
    std::vector<uint32_t> vertex_node(mesh.positions.size());
    for (size_t v = 0; v < mesh.positions.size(); ++v) {
      const Vec3& p = mesh.positions[v];
      const uint32_t band = static_cast<uint32_t>(std::floor(std::abs(p.y() * 7.0 + p.x() * 3.0)));
      vertex_node[v] = v % 5 == 4 ? kInvalidIndex : band % c.nodes;
    }
    SkinOptions options;
    options.bridge_gap = c.bridge_gap;
    if (c.bridge_gap > 0) {
      ASSERT_TRUE(HasGapBridges(mesh, c.bridge_gap).value()) << "the pieces case has bridges";
    }
    auto binding = ComputeSkinBinding(mesh, vertex_node, c.nodes, options);
    ASSERT_TRUE(binding.ok()) << binding.status().ToString();
    const SkinBinding expected = ReferenceBinding(mesh, vertex_node, c.nodes, options);
    ASSERT_EQ(binding->vertices.size(), expected.vertices.size());
    size_t blended = 0;
    for (size_t v = 0; v < expected.vertices.size(); ++v) {
      for (int i = 0; i < SkinBinding::kMaxInfluences; ++i) {
        ASSERT_EQ(binding->vertices[v][i].node, expected.vertices[v][i].node) << c.nodes << " nodes, vertex " << v;
        ASSERT_EQ(binding->vertices[v][i].weight, expected.vertices[v][i].weight) << c.nodes << " nodes, vertex " << v;
      }
      blended += expected.vertices[v][1].weight > 0;
    }
    EXPECT_GT(blended, expected.vertices.size() / 10) << "a case where weights blend: " << c.nodes << " nodes";
  }
}

TEST(Reconstruct, PaperMethodNeedsVertexNodes) {
  EncodedSegment s = SegmentWithMotion([](const Vec3& p, uint32_t) -> Vec3 { return p; }, 1);
  s.graph.vertex_node.clear();
  std::vector<Vec3> out;
  EXPECT_FALSE(Reconstruct(s, 0, ReconstructMethod::kPaper, out).ok());
}

}  // namespace
}  // namespace amrg

// Stage 6: both reconstructions on a synthetic segment with known motion.
#include <gtest/gtest.h>

#include <cmath>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/reconstruct.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"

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

TEST(Reconstruct, PaperMethodNeedsVertexNodes) {
  EncodedSegment s = SegmentWithMotion([](const Vec3& p, uint32_t) -> Vec3 { return p; }, 1);
  s.graph.vertex_node.clear();
  std::vector<Vec3> out;
  EXPECT_FALSE(Reconstruct(s, 0, ReconstructMethod::kPaper, out).ok());
}

}  // namespace
}  // namespace amrg

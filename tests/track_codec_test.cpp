// Track, graph and skin-binding coders: accuracy, lockstep (bit-exact
// re-decode), determinism, compactness, hostile input.
#include <gtest/gtest.h>

#include <random>

#include "amrg/container.h"
#include "codec_test_util.h"

namespace amrg {
namespace {

using testing::MakeSmoothTracks;
using testing::MaxAbsDiff;

double RotationAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.normalized().angularDistance(b.normalized());  // sign-independent
}

TEST(TrackCodec, RoundTripWithinHalfAStepPerCoordinate) {
  const NodeTracks tracks = MakeSmoothTracks(40, 60, /*rotations=*/true);
  auto bytes = EncodeTracks(tracks);
  ASSERT_TRUE(bytes.ok()) << bytes.status().message();
  auto decoded = DecodeTracks(*bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().message();
  ASSERT_EQ(decoded->node_count, 40u);
  ASSERT_EQ(decoded->frame_count, 60u);
  EXPECT_EQ(decoded->step, tracks.step);
  EXPECT_EQ(decoded->status, tracks.status);
  double worst = 0, worst_angle = 0;
  for (size_t i = 0; i < tracks.positions.size(); ++i) {
    worst = std::max(worst, MaxAbsDiff(decoded->positions[i], tracks.positions[i]));
    worst_angle = std::max(worst_angle, RotationAngle(decoded->rotations[i], tracks.rotations[i]));
    EXPECT_NEAR(decoded->rotations[i].norm(), 1.0, 1e-12);
  }
  EXPECT_LE(worst, 0.5 * tracks.step * (1 + 1e-9));
  // Smallest three: component step s = 1/(√2·(2^(bits-1)-1)); each stored
  // component is off by ≤ s/2, the implied one by ≤ 1.5 s (it is ≥ 1/2), so
  // |Δq| ≤ √3 s and the angle ≤ 2|Δq| ≈ 3.5 s.
  const double component_step = 1.0 / (std::sqrt(2.0) * ((1 << (tracks.rotation_bits - 1)) - 1));
  EXPECT_LT(worst_angle, 3.5 * component_step);
}

TEST(TrackCodec, ReDecodeIsBitExactAndQuantisationIsIdempotent) {
  const NodeTracks tracks = MakeSmoothTracks(25, 40, true, 3, /*noise=*/1e-3);
  auto q1 = QuantizeTracks(tracks);
  ASSERT_TRUE(q1.ok());
  auto bytes = EncodeTracks(tracks);
  ASSERT_TRUE(bytes.ok());
  auto d1 = DecodeTracks(*bytes);
  auto d2 = DecodeTracks(*bytes);
  ASSERT_TRUE(d1.ok() && d2.ok());
  // What the encoder sees (QuantizeTracks) is exactly what the decoder returns.
  EXPECT_EQ(d1->positions, q1->positions);
  EXPECT_EQ(d1->positions, d2->positions);
  for (size_t i = 0; i < d1->rotations.size(); ++i) {
    ASSERT_EQ(d1->rotations[i].coeffs(), q1->rotations[i].coeffs()) << i;
    ASSERT_EQ(d1->rotations[i].coeffs(), d2->rotations[i].coeffs()) << i;
  }
  // Quantising quantised positions changes nothing.
  auto q2 = QuantizeTracks(*q1);
  ASSERT_TRUE(q2.ok());
  EXPECT_EQ(q2->positions, q1->positions);
  for (size_t i = 0; i < q1->rotations.size(); ++i) {
    ASSERT_EQ(q2->rotations[i].coeffs(), q1->rotations[i].coeffs()) << i;
  }
}

// Rotations whose largest components tie (or nearly) are where smallest-three
// quantisation can pick a different implied component on re-encoding
// (fuzz_roundtrip found (0.5, 0.5, 0.5, 0.5) at 14 bits). Quantising the
// quantised tracks again must change no bit, at every bit depth.
TEST(TrackCodec, QuantisationIsAFixedPointAtTies) {
  std::vector<Eigen::Quaterniond> rotations;
  const double h = 0.5, r = std::sqrt(0.5), t = 1.0 / std::sqrt(3.0);
  for (double sw : {1.0, -1.0})
    for (double sx : {1.0, -1.0}) {
      rotations.emplace_back(h * sw, h * sx, h, h);
      rotations.emplace_back(r * sw, r * sx, 0, 0);
      rotations.emplace_back(0, r * sw, 0, r * sx);
      rotations.emplace_back(t * sw, 0, t * sx, t);
    }
  std::mt19937 rng(3);
  std::normal_distribution<double> tiny(0.0, 1e-5);
  for (int i = 0; i < 400; ++i) {  // within a step of a tie
    Eigen::Quaterniond q(h + tiny(rng), h + tiny(rng), (i % 2 ? -h : h) + tiny(rng), h + tiny(rng));
    rotations.push_back(q.normalized());
  }
  NodeTracks tracks;
  tracks.node_count = 1;
  tracks.frame_count = static_cast<uint32_t>(rotations.size());
  tracks.step = 1e-3;
  tracks.positions.assign(rotations.size(), Vec3::Zero());
  tracks.status.assign(rotations.size(), TrackStatus::kMatched);
  tracks.rotations = rotations;
  for (int bits = 8; bits <= 24; ++bits) {
    tracks.rotation_bits = bits;
    auto q1 = QuantizeTracks(tracks);
    ASSERT_TRUE(q1.ok()) << q1.status().message();
    auto q2 = QuantizeTracks(*q1);
    ASSERT_TRUE(q2.ok()) << q2.status().message();
    const double component_step = 1.0 / (std::sqrt(2.0) * ((1 << (bits - 1)) - 1));
    for (size_t i = 0; i < rotations.size(); ++i) {
      ASSERT_EQ(q2->rotations[i].coeffs(), q1->rotations[i].coeffs()) << "bits " << bits << ", rotation " << i;
      // The canonical step moves a tie by a few component steps at most.
      EXPECT_LT(RotationAngle(q1->rotations[i], rotations[i]), 8 * component_step) << bits << " " << i;
    }
  }
}

TEST(TrackCodec, EncodingIsDeterministic) {
  const NodeTracks tracks = MakeSmoothTracks(30, 50, true);
  auto a = EncodeTracks(tracks);
  auto b = EncodeTracks(tracks);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

// The headline number: bits per coordinate on smooth trajectories at the
// default step (0.01 % of the diagonal).
TEST(TrackCodec, SmoothTrajectoriesCostFewBitsPerCoordinate) {
  for (double noise : {0.0, 2e-4}) {
    const NodeTracks tracks = MakeSmoothTracks(100, 60, false, 9, noise);
    auto bytes = EncodeTracks(tracks);
    ASSERT_TRUE(bytes.ok());
    const double coords = 3.0 * tracks.node_count * tracks.frame_count;
    const double bits = 8.0 * bytes->size() / coords;
    std::cout << "[ tracks ] 100 nodes x 60 frames, noise " << noise << " (= " << noise / tracks.step
              << " steps): " << bytes->size() << " B, " << bits << " bits/coordinate\n";
    EXPECT_LT(bits, noise == 0 ? 4.0 : 7.0);
  }
  const NodeTracks rotating = MakeSmoothTracks(100, 60, true, 9);
  auto with_rotations = EncodeTracks(rotating);
  auto without = EncodeTracks(MakeSmoothTracks(100, 60, false, 9));
  ASSERT_TRUE(with_rotations.ok() && without.ok());
  const double rot_bits = 8.0 * (with_rotations->size() - without->size()) / (3.0 * 100 * 60);
  std::cout << "[ tracks ] rotations (smallest three, " << rotating.rotation_bits << " bits): " << rot_bits
            << " bits/component\n";
  EXPECT_LT(rot_bits, 8.0);
}

TEST(TrackCodec, PredictionBeatsRawQuantisedValues) {
  // Static and linearly moving nodes cost next to nothing.
  NodeTracks t;
  t.node_count = 20;
  t.frame_count = 100;
  t.step = 1e-4;
  for (uint32_t f = 0; f < t.frame_count; ++f) {
    for (uint32_t n = 0; n < t.node_count; ++n) {
      t.positions.push_back(Vec3(0.01 * n, 0.5, 0.2) + (n % 2 ? Vec3(0.001 * f, -0.0005 * f, 0.0) : Vec3::Zero()));
      t.status.push_back(TrackStatus::kMatched);
    }
  }
  auto bytes = EncodeTracks(t);
  ASSERT_TRUE(bytes.ok());
  EXPECT_LT(bytes->size(), 200u) << "2000 node-frames";
}

TEST(TrackCodec, EdgeCases) {
  for (auto [nodes, frames] : {std::pair<uint32_t, uint32_t>{0, 0}, {0, 5}, {5, 0}, {1, 1}, {1, 2}, {3, 1}}) {
    NodeTracks t = MakeSmoothTracks(nodes, frames, true);
    auto bytes = EncodeTracks(t);
    ASSERT_TRUE(bytes.ok()) << nodes << "x" << frames << ": " << bytes.status().message();
    auto d = DecodeTracks(*bytes);
    ASSERT_TRUE(d.ok()) << nodes << "x" << frames << ": " << d.status().message();
    EXPECT_EQ(d->positions.size(), static_cast<size_t>(nodes) * frames);
  }
  NodeTracks t = MakeSmoothTracks(3, 3, false);
  NodeTracks bad = t;
  bad.step = 0;
  EXPECT_FALSE(EncodeTracks(bad).ok());
  bad = t;
  bad.positions[4].x() = 1e9;  // 1e9 / 2e-4 > 2^30
  EXPECT_FALSE(EncodeTracks(bad).ok());
  bad = t;
  bad.positions[4].z() = std::nan("");
  EXPECT_FALSE(EncodeTracks(bad).ok());
  bad = t;
  bad.status.pop_back();
  EXPECT_FALSE(EncodeTracks(bad).ok());
  bad = t;
  bad.status[0] = static_cast<TrackStatus>(7);
  EXPECT_FALSE(EncodeTracks(bad).ok());
  bad = MakeSmoothTracks(3, 3, true);
  bad.rotations[1] = Eigen::Quaterniond(0, 0, 0, 0);
  EXPECT_FALSE(EncodeTracks(bad).ok());
}

TEST(TrackCodec, DecoderRejectsHostileInput) {
  auto bytes = EncodeTracks(MakeSmoothTracks(10, 12, true));
  ASSERT_TRUE(bytes.ok());
  for (size_t len = 0; len < bytes->size(); ++len) {
    EXPECT_FALSE(DecodeTracks(std::string_view(bytes->data(), len)).ok()) << len;
  }
  EXPECT_FALSE(DecodeTracks(*bytes + "x").ok());
  std::mt19937 rng(1);
  for (int i = 0; i < 3000; ++i) {
    std::string damaged = *bytes;
    damaged[rng() % damaged.size()] = static_cast<char>(rng());
    auto d = DecodeTracks(damaged);
    if (d.ok()) {
      EXPECT_EQ(d->positions.size(), static_cast<size_t>(d->node_count) * d->frame_count);
    }
  }
  // Claims of huge sizes are refused before any allocation.
  std::string huge;
  huge += "\x80\x80\x04";  // 65536 nodes
  huge += "\x40";          // × 64 frames = 2^22 node-frames (the limit)
  huge += std::string("\x00", 1) + std::string("\x00\x00\x00\x00\x00\x00\xf0\x3f", 8) + std::string("\x00", 1);
  huge += std::string(16, '\0');
  auto d = DecodeTracks(huge);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("cannot fit"), std::string::npos) << d.status().message();
  std::string over = "\x80\x80\x04\x41";  // 65536 × 65 > limit
  over += std::string(20, '\0');
  d = DecodeTracks(over);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("exceed the limit"), std::string::npos) << d.status().message();
}

// ---- graph ----

GraphDescription MakeGraph(uint32_t nodes, uint32_t vertices) {
  GraphDescription g;
  for (uint32_t n = 0; n < nodes; ++n) {
    GraphNode node;
    node.level = static_cast<uint8_t>(n % 6);
    node.interval = n % (1u << node.level);
    node.parent = n == 0 ? kInvalidIndex : n / 2;
    for (uint32_t k = 1; k <= n % 3 && k <= n; ++k) node.lower_neighbors.push_back(n - k);
    g.nodes.push_back(node);
  }
  for (uint32_t v = 0; v < vertices; ++v) g.vertex_node.push_back(v % 97 == 0 ? kInvalidIndex : (v / 40) % nodes);
  return g;
}

bool SameGraph(const GraphDescription& a, const GraphDescription& b) {
  if (a.nodes.size() != b.nodes.size() || a.vertex_node != b.vertex_node) return false;
  for (size_t i = 0; i < a.nodes.size(); ++i) {
    const GraphNode &x = a.nodes[i], &y = b.nodes[i];
    if (x.level != y.level || x.interval != y.interval || x.parent != y.parent || x.lower_neighbors != y.lower_neighbors) {
      return false;
    }
  }
  return true;
}

TEST(GraphCodec, RoundTripIsExact) {
  for (auto [nodes, vertices] : {std::pair<uint32_t, uint32_t>{0, 0}, {1, 0}, {50, 3000}, {300, 10000}}) {
    const GraphDescription g = MakeGraph(nodes, vertices);
    auto bytes = EncodeGraph(g);
    ASSERT_TRUE(bytes.ok()) << bytes.status().message();
    auto d = DecodeGraph(*bytes);
    ASSERT_TRUE(d.ok()) << d.status().message();
    EXPECT_TRUE(SameGraph(g, *d));
    if (vertices == 10000) {
      std::cout << "[ graph ] 300 nodes + 10000 vertex labels: " << bytes->size() << " B\n";
    }
  }
}

TEST(GraphCodec, RejectsInvalidGraphsAndHostileBytes) {
  GraphDescription g = MakeGraph(10, 100);
  GraphDescription bad = g;
  bad.nodes[3].interval = 1u << bad.nodes[3].level;
  EXPECT_FALSE(EncodeGraph(bad).ok());
  bad = g;
  bad.nodes[3].parent = 3;
  EXPECT_FALSE(EncodeGraph(bad).ok());
  bad = g;
  bad.nodes[3].lower_neighbors.push_back(10);
  EXPECT_FALSE(EncodeGraph(bad).ok());
  bad = g;
  bad.vertex_node[5] = 10;
  EXPECT_FALSE(EncodeGraph(bad).ok());
  auto bytes = EncodeGraph(g);
  ASSERT_TRUE(bytes.ok());
  for (size_t len = 0; len < bytes->size(); ++len) {
    EXPECT_FALSE(DecodeGraph(std::string_view(bytes->data(), len)).ok()) << len;
  }
  std::mt19937 rng(2);
  for (int i = 0; i < 3000; ++i) {
    std::string damaged = *bytes;
    damaged[rng() % damaged.size()] = static_cast<char>(rng());
    auto d = DecodeGraph(damaged);
    if (!d.ok()) continue;
    for (const GraphNode& n : d->nodes) {
      for (uint32_t m : n.lower_neighbors) ASSERT_LT(m, d->nodes.size());
    }
    for (uint32_t l : d->vertex_node) ASSERT_TRUE(l == kInvalidIndex || l < d->nodes.size());
  }
}

// ---- skin binding ----

SkinBinding MakeBinding(uint32_t vertices, uint32_t nodes, uint16_t weight_one) {
  SkinBinding b;
  b.weight_one = weight_one;
  b.vertices.resize(vertices);
  for (uint32_t v = 0; v < vertices; ++v) {
    const double x = v / 37.0;
    const uint32_t a = static_cast<uint32_t>(x) % nodes;
    const double f = x - std::floor(x);
    if (v % 50 == 0) continue;  // no influence
    if (v % 7 == 0) {
      b.vertices[v][0] = {a, weight_one};
      continue;
    }
    const uint16_t w0 = static_cast<uint16_t>(std::max(1L, std::lround((1 - f) * 0.8 * weight_one)));
    const uint16_t w2 = static_cast<uint16_t>(std::max(1L, std::lround(0.1 * weight_one)));
    b.vertices[v][0] = {a, w0};
    b.vertices[v][1] = {(a + 1) % nodes, static_cast<uint16_t>(weight_one - w0 - w2)};
    b.vertices[v][2] = {(a + 5) % nodes, w2};
  }
  return b;
}

TEST(SkinCodec, RoundTripIsExact) {
  for (uint16_t one : {uint16_t{65535}, uint16_t{255}}) {
    const SkinBinding b = MakeBinding(10000, 64, one);
    auto bytes = EncodeSkinBinding(b, 64);
    ASSERT_TRUE(bytes.ok()) << bytes.status().message();
    auto d = DecodeSkinBinding(*bytes, 64);
    ASSERT_TRUE(d.ok()) << d.status().message();
    EXPECT_EQ(d->weight_one, one);
    ASSERT_EQ(d->vertices.size(), b.vertices.size());
    for (size_t v = 0; v < b.vertices.size(); ++v) {
      for (int i = 0; i < 4; ++i) {
        ASSERT_EQ(d->vertices[v][i].node, b.vertices[v][i].node) << v;
        ASSERT_EQ(d->vertices[v][i].weight, b.vertices[v][i].weight) << v;
      }
    }
    std::cout << "[ skin ] 10000 vertices, weight_one " << one << ": " << bytes->size() << " B\n";
  }
}

TEST(SkinCodec, RejectsInvalidBindingsAndHostileBytes) {
  const SkinBinding b = MakeBinding(500, 8, 1000);
  SkinBinding bad = b;
  bad.vertices[1][0].weight += 1;  // sum ≠ weight_one
  EXPECT_FALSE(EncodeSkinBinding(bad, 8).ok());
  bad = b;
  bad.vertices[1][3] = {2, 0};  // unused entry not {0, 0}
  EXPECT_FALSE(EncodeSkinBinding(bad, 8).ok());
  EXPECT_FALSE(EncodeSkinBinding(b, 5).ok());  // node index ≥ node_count
  auto bytes = EncodeSkinBinding(b, 8);
  ASSERT_TRUE(bytes.ok());
  EXPECT_FALSE(DecodeSkinBinding(*bytes, 5).ok());
  for (size_t len = 0; len < bytes->size(); ++len) {
    EXPECT_FALSE(DecodeSkinBinding(std::string_view(bytes->data(), len), 8).ok()) << len;
  }
  std::mt19937 rng(3);
  for (int i = 0; i < 3000; ++i) {
    std::string damaged = *bytes;
    damaged[rng() % damaged.size()] = static_cast<char>(rng());
    auto d = DecodeSkinBinding(damaged, 8);
    if (!d.ok()) continue;
    for (const auto& inf : d->vertices) {
      uint32_t sum = 0;
      for (const SkinInfluence& s : inf) {
        ASSERT_LT(s.node, 8u);
        sum += s.weight;
      }
      ASSERT_TRUE(sum == 0 || sum == d->weight_one);
    }
  }
}

}  // namespace
}  // namespace amrg

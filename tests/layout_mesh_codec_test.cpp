// Own-layout base mesh (BMSH flag bit 2, src/layout_mesh_codec.cpp): the
// input's vertex order and face list exactly, positions within half a step,
// colours exact; hostile bytes refused; sizes on the shared sequences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <random>

#include "amrg/container.h"
#include "amrg/io.h"
#include "codec_test_util.h"
#include "codecs.h"

namespace amrg {
namespace {
using testing::MakeSeamTube;

BaseMeshOptions ExactLayout(int bits = 12) {
  BaseMeshOptions o;
  o.exact_layout = true;
  o.keep_uvs = false;
  o.position_bits = bits;
  return o;
}

double Step(const Frame& f, int bits) {
  Vec3 lo = f.positions[0], hi = lo;
  for (const Vec3& p : f.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  return (hi - lo).maxCoeff() / ((1 << bits) - 1);
}

// A tube whose vertices and faces are shuffled (no order to exploit), with
// what exported meshes carry: a degenerate face, a flipped face, a third face
// on one edge, a vertex no face uses, per-vertex colours.
Frame HardLayout() {
  Frame tube = MakeSeamTube(12, 6);
  tube.uvs.clear();
  tube.uv_triangles.clear();
  std::mt19937 rng(11);
  std::vector<uint32_t> perm(tube.positions.size());
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), rng);
  Frame f;
  f.positions.resize(tube.positions.size());
  for (size_t v = 0; v < perm.size(); ++v) f.positions[perm[v]] = tube.positions[v];
  for (const Triangle& t : tube.triangles) f.triangles.push_back({perm[t[0]], perm[t[1]], perm[t[2]]});
  std::shuffle(f.triangles.begin(), f.triangles.end(), rng);
  const Triangle first = f.triangles[0];
  f.triangles.push_back({first[0], first[0], first[1]});  // degenerate
  f.triangles.push_back({first[0], first[2], first[1]});  // flipped copy: a third face on its edges
  f.positions.push_back(Vec3(5, 5, 5));                   // unreferenced
  for (size_t v = 0; v < f.positions.size(); ++v)
    f.colors.push_back(Rgb8{static_cast<uint8_t>(v * 7), static_cast<uint8_t>(255 - v), static_cast<uint8_t>(v * v)});
  return f;
}

TEST(LayoutMeshCodec, KeepsVertexOrderFacesAndColoursExactly) {
  for (bool shuffled : {false, true}) {
    Frame input = shuffled ? HardLayout() : MakeSeamTube(10, 5);
    input.uvs.clear();
    input.uv_triangles.clear();
    auto encoded = EncodeBaseMeshCanonical(input, ExactLayout());
    ASSERT_TRUE(encoded.ok()) << encoded.status().ToString();
    const Frame& d = encoded->mesh;
    EXPECT_EQ(d.triangles, input.triangles) << "faces in order, corners in order";
    ASSERT_EQ(d.positions.size(), input.positions.size());
    const double half = 0.5 * Step(input, 12) * (1 + 1e-9);
    for (size_t v = 0; v < d.positions.size(); ++v)
      for (int a = 0; a < 3; ++a) ASSERT_LE(std::fabs(d.positions[v][a] - input.positions[v][a]), half) << v;
    ASSERT_EQ(d.colors.size(), input.colors.size());
    for (size_t v = 0; v < d.colors.size(); ++v)
      EXPECT_TRUE(d.colors[v].r == input.colors[v].r && d.colors[v].g == input.colors[v].g &&
                  d.colors[v].b == input.colors[v].b);
    // The reader gives back what the encoder kept, bit for bit.
    auto again = DecodeBaseMesh(encoded->bytes);
    ASSERT_TRUE(again.ok()) << again.status().ToString();
    EXPECT_EQ(again->positions, d.positions);
    EXPECT_EQ(again->triangles, d.triangles);
  }
}

// The mesh with its vertices renumbered in the order the faces first use
// them (what many exporters write).
Frame InFaceOrder(const Frame& in) {
  std::vector<uint32_t> index(in.positions.size(), UINT32_MAX);
  Frame out;
  for (const Triangle& t : in.triangles) {
    Triangle r;
    for (int c = 0; c < 3; ++c) {
      if (index[t[c]] == UINT32_MAX) {
        index[t[c]] = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(in.positions[t[c]]);
      }
      r[c] = index[t[c]];
    }
    out.triangles.push_back(r);
  }
  return out;
}

// Both codings (1.4's and 1.5's) give back the layout exactly and reject
// every truncation; 1.5's names a vertex new in face order with one
// decision, so a mesh numbered that way costs far less, and one numbered at
// random about the same.
TEST(LayoutMeshCodec, BothCodingsKeepTheLayoutAndThe15OneNamesFaceOrderVerticesCheaply) {
  Frame tube = MakeSeamTube(40, 20);
  tube.uvs.clear();
  tube.uv_triangles.clear();
  const Frame ordered = InFaceOrder(tube), shuffled = HardLayout();
  for (const Frame* input : {&ordered, &shuffled}) {
    size_t bytes[2] = {0, 0};
    for (internal::LayoutCoding coding : {internal::LayoutCoding::k14, internal::LayoutCoding::k15}) {
      const bool colors = input->has_colors();
      auto stream = internal::EncodeLayoutMesh(*input, 12, colors, coding);
      ASSERT_TRUE(stream.ok()) << stream.status().ToString();
      bytes[coding == internal::LayoutCoding::k15] = stream->size();
      const auto V = static_cast<uint32_t>(input->positions.size()), F = static_cast<uint32_t>(input->triangles.size());
      auto decoded = internal::DecodeLayoutMesh(*stream, V, F, colors, coding);
      ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
      EXPECT_EQ(decoded->triangles, input->triangles);
      const double half = 0.5 * Step(*input, 12) * (1 + 1e-9);
      for (size_t v = 0; v < V; ++v)
        for (int a = 0; a < 3; ++a) ASSERT_LE(std::fabs(decoded->positions[v][a] - input->positions[v][a]), half);
      for (size_t len = 0; len < stream->size(); len += 1 + len / 16)
        EXPECT_FALSE(internal::DecodeLayoutMesh(std::string_view(stream->data(), len), V, F, colors, coding).ok())
            << len;
    }
    std::cout << "[ own layout ] " << (input == &ordered ? "face-order numbering" : "random numbering") << ": 1.4 "
              << bytes[0] << " B, 1.5 " << bytes[1] << " B\n";
    if (input == &ordered) {
      EXPECT_LT(bytes[1], bytes[0] * 8 / 10);
    } else {
      EXPECT_LT(bytes[1], bytes[0] * 105 / 100);
    }
  }
}

TEST(LayoutMeshCodec, DecoderRejectsTruncatedAndCorruptedStreams) {
  auto encoded = EncodeBaseMeshCanonical(HardLayout(), ExactLayout());
  ASSERT_TRUE(encoded.ok());
  const std::string& bytes = encoded->bytes;
  for (size_t len = 0; len < bytes.size(); ++len)
    EXPECT_FALSE(DecodeBaseMesh(std::string_view(bytes.data(), len)).ok()) << len;
  std::mt19937 rng(7);
  int accepted = 0;
  for (int i = 0; i < 3000; ++i) {
    std::string damaged = bytes;
    const int edits = 1 + static_cast<int>(rng() % 3);
    for (int e = 0; e < edits; ++e) damaged[rng() % damaged.size()] = static_cast<char>(rng());
    auto decoded = DecodeBaseMesh(damaged);
    if (!decoded.ok()) continue;
    ++accepted;
    for (const Triangle& t : decoded->triangles)
      for (uint32_t v : t) ASSERT_LT(v, decoded->positions.size());
    for (const Vec3& p : decoded->positions) ASSERT_TRUE(p.allFinite());
  }
  std::cout << "[ corrupted own-layout BMSH ] " << accepted << " of 3000 decoded to a valid mesh\n";
  EXPECT_LT(accepted, 3000);
}

TEST(LayoutMeshCodec, DecodeMemoryCountsAgainstTheBudget) {
  const Frame input = HardLayout();
  auto encoded = EncodeBaseMeshCanonical(input, ExactLayout());
  ASSERT_TRUE(encoded.ok());
  DecodeBudget budget = DecodeBudget::FormatLimits();
  budget.max_memory_bytes = internal::EstimateLayoutMeshDecodeBytes(input.positions.size(), input.triangles.size());
  EXPECT_TRUE(DecodeBaseMesh(encoded->bytes, budget).ok());
  budget.max_memory_bytes -= 1;
  auto refused = DecodeBaseMesh(encoded->bytes, budget);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kResourceExhausted) << refused.status().ToString();
}

// Frame 0 of the shared consistent sequences at 8 bits (the bits E = 1
// gives): Draco's sequential stream, the 1.1–1.3 exact layout, took
// 86 074 B on samba and 24 559 B on cesiumman_walk.
TEST(LayoutMeshCodec, SharedSequencesFrameZeroSizes) {
  const std::string root = AMRG_SHARED_DATA_DIR;
  int tested = 0;
  for (const auto& [name, draco_sequential] : {std::pair<const char*, size_t>{"samba", 86074},
                                               std::pair<const char*, size_t>{"cesiumman_walk", 24559}}) {
    const std::string path = root + "/" + name + "/frame_0000.obj.gz";
    if (!std::filesystem::exists(path)) continue;
    auto frame = ReadFrame(path);
    ASSERT_TRUE(frame.ok()) << frame.status().message();
    auto encoded = EncodeBaseMeshCanonical(*frame, ExactLayout(8));
    ASSERT_TRUE(encoded.ok()) << encoded.status().message();
    std::cout << "[ " << name << " ] own layout " << encoded->bytes.size() << " B at 8 bits (Draco sequential "
              << draco_sequential << " B)\n";
    EXPECT_LT(encoded->bytes.size(), draco_sequential * 6 / 10);
    EXPECT_EQ(encoded->mesh.triangles, frame->triangles);
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "no shared data under " << root;
}

}  // namespace
}  // namespace amrg

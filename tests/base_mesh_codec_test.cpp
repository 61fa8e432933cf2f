// Base mesh coder (Draco): accuracy, UV seams, colours, determinism, hostile
// input, and sizes on the shared sequences.
#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <random>
#include <set>

#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/shapes.h"
#include "codec_test_util.h"

namespace amrg {
namespace {

using testing::MakeSeamTube;

double LargestSide(const std::vector<Vec3>& p) {
  Vec3 lo = p[0], hi = p[0];
  for (const Vec3& v : p) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  return (hi - lo).maxCoeff();
}

// Draco's position step for `bits` on this mesh (largest bbox side / (2^bits - 1)).
double PositionStep(const Frame& f, int bits) { return LargestSide(f.positions) / ((1 << bits) - 1); }

// For each decoded vertex, the original vertex nearest to it (brute force).
std::vector<uint32_t> NearestOriginal(const Frame& original, const Frame& decoded, double* max_distance) {
  std::vector<uint32_t> map(decoded.positions.size());
  *max_distance = 0;
  for (size_t d = 0; d < decoded.positions.size(); ++d) {
    double best = 1e300;
    for (size_t o = 0; o < original.positions.size(); ++o) {
      const double dist = (decoded.positions[d] - original.positions[o]).squaredNorm();
      if (dist < best) best = dist, map[d] = static_cast<uint32_t>(o);
    }
    *max_distance = std::max(*max_distance, std::sqrt(best));
  }
  return map;
}

Triangle Canonical(Triangle t) {  // rotate so the smallest index comes first (keeps orientation)
  while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]};
  return t;
}

TEST(BaseMeshCodec, RoundTripWithinQuantisationStepKeepsConnectivity) {
  const Frame original = MakeIcosphere(3);
  auto encoded = EncodeBaseMeshCanonical(original);
  ASSERT_TRUE(encoded.ok()) << encoded.status().message();
  const Frame& decoded = encoded->mesh;
  ASSERT_EQ(decoded.positions.size(), original.positions.size());
  ASSERT_EQ(decoded.triangles.size(), original.triangles.size());
  double max_distance;
  const std::vector<uint32_t> map = NearestOriginal(original, decoded, &max_distance);
  // Quantisation error ≤ half a step per axis → ≤ √3/2 steps in distance.
  EXPECT_LE(max_distance, 0.87 * PositionStep(original, 14));
  EXPECT_EQ(std::set<uint32_t>(map.begin(), map.end()).size(), original.positions.size()) << "not a bijection";
  std::set<Triangle> expected, got;
  for (const Triangle& t : original.triangles) expected.insert(Canonical(t));
  for (const Triangle& t : decoded.triangles) got.insert(Canonical({map[t[0]], map[t[1]], map[t[2]]}));
  EXPECT_EQ(got, expected) << "connectivity or orientation changed";
  EXPECT_FALSE(decoded.has_uvs());
  EXPECT_FALSE(decoded.has_colors());
}

TEST(BaseMeshCodec, UvSeamsAreWeldedAndUvsKeptPerCorner) {
  const Frame original = MakeSeamTube(12, 6);
  ASSERT_EQ(original.positions.size(), 72u);
  ASSERT_EQ(original.uvs.size(), 78u);  // the seam column twice
  auto encoded = EncodeBaseMeshCanonical(original);
  ASSERT_TRUE(encoded.ok()) << encoded.status().message();
  const Frame& decoded = encoded->mesh;
  // One vertex per original vertex: the seam is not torn.
  EXPECT_EQ(decoded.positions.size(), 72u);
  ASSERT_TRUE(decoded.has_uvs());
  ASSERT_EQ(decoded.uv_triangles.size(), decoded.triangles.size());
  double max_distance;
  const std::vector<uint32_t> map = NearestOriginal(original, decoded, &max_distance);
  EXPECT_LE(max_distance, 0.87 * PositionStep(original, 14));
  // Every decoded corner's UV is the original corner's UV (within the UV step).
  std::map<Triangle, Triangle> original_uv;  // canonical triangle → its uv triangle, same rotation
  for (size_t f = 0; f < original.triangles.size(); ++f) {
    Triangle t = original.triangles[f], u = original.uv_triangles[f];
    while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]}, u = {u[1], u[2], u[0]};
    original_uv[t] = u;
  }
  const double uv_step = 1.0 / ((1 << 12) - 1);
  double max_uv_error = 0;
  for (size_t f = 0; f < decoded.triangles.size(); ++f) {
    Triangle t = {map[decoded.triangles[f][0]], map[decoded.triangles[f][1]], map[decoded.triangles[f][2]]};
    Triangle u = decoded.uv_triangles[f];
    while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]}, u = {u[1], u[2], u[0]};
    auto it = original_uv.find(t);
    ASSERT_NE(it, original_uv.end());
    for (int c = 0; c < 3; ++c) {
      max_uv_error = std::max(max_uv_error, (decoded.uvs[u[c]] - original.uvs[it->second[c]]).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_LE(max_uv_error, 0.51 * uv_step);
  // A seam vertex has two different UVs in the decoded mesh too.
  std::map<uint32_t, std::set<uint32_t>> uvs_of_vertex;
  for (size_t f = 0; f < decoded.triangles.size(); ++f) {
    for (int c = 0; c < 3; ++c) uvs_of_vertex[decoded.triangles[f][c]].insert(decoded.uv_triangles[f][c]);
  }
  size_t seam_vertices = 0;
  for (const auto& [v, uvs] : uvs_of_vertex) seam_vertices += uvs.size() > 1;
  EXPECT_EQ(seam_vertices, 6u);
}

TEST(BaseMeshCodec, ColoursAreKeptExactly) {
  const Frame original = MakeSeamTube(10, 7);
  auto encoded = EncodeBaseMeshCanonical(original);
  ASSERT_TRUE(encoded.ok());
  const Frame& decoded = encoded->mesh;
  ASSERT_EQ(decoded.colors.size(), decoded.positions.size());
  double max_distance;
  const std::vector<uint32_t> map = NearestOriginal(original, decoded, &max_distance);
  for (size_t v = 0; v < decoded.positions.size(); ++v) {
    EXPECT_EQ(decoded.colors[v], original.colors[map[v]]) << "vertex " << v;
  }
  BaseMeshOptions no_colors;
  no_colors.keep_colors = false;
  auto plain = EncodeBaseMeshCanonical(original, no_colors);
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->mesh.has_colors());
  EXPECT_LT(plain->bytes.size(), encoded->bytes.size());
  auto color_bytes = EstimateBaseMeshColorBytes(encoded->bytes);
  ASSERT_TRUE(color_bytes.ok());
  EXPECT_GT(*color_bytes, 0u);
  EXPECT_LT(*color_bytes, encoded->bytes.size());
  EXPECT_EQ(*EstimateBaseMeshColorBytes(plain->bytes), 0u);
}

TEST(BaseMeshCodec, EncodingIsDeterministicAndCanonicalDecodeIsStable) {
  const Frame original = MakeCube(6);
  auto a = EncodeBaseMesh(original);
  auto b = EncodeBaseMesh(original);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
  auto canonical = EncodeBaseMeshCanonical(original);
  ASSERT_TRUE(canonical.ok());
  EXPECT_EQ(canonical->bytes, *a);
  auto decoded = DecodeBaseMesh(*a);
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(decoded->positions, canonical->mesh.positions);
  EXPECT_EQ(decoded->triangles, canonical->mesh.triangles);
}

TEST(BaseMeshCodec, QuantisationBitsTradeSizeForAccuracy) {
  const Frame original = MakeIcosphere(4);
  size_t previous = 0;
  for (int bits : {16, 14, 11, 8}) {
    BaseMeshOptions o;
    o.position_bits = bits;
    auto e = EncodeBaseMeshCanonical(original, o);
    ASSERT_TRUE(e.ok());
    if (previous) {
      EXPECT_LT(e->bytes.size(), previous) << bits;
    }
    previous = e->bytes.size();
  }
}

TEST(BaseMeshCodec, RejectsInvalidInputAndOptions) {
  Frame f = MakeSeamTube(6, 3);
  BaseMeshOptions fast;
  fast.encoding_speed = 7;
  EXPECT_EQ(EncodeBaseMesh(f, fast).status().code(), StatusCode::kInvalidArgument);
  Frame bad = f;
  bad.triangles[3][1] = 999;
  EXPECT_FALSE(EncodeBaseMesh(bad).ok());
  bad = f;
  bad.positions[2].x() = std::nan("");
  EXPECT_FALSE(EncodeBaseMesh(bad).ok());
  bad = f;
  bad.uv_triangles.pop_back();
  EXPECT_FALSE(EncodeBaseMesh(bad).ok());
  bad = f;
  bad.colors.pop_back();
  EXPECT_FALSE(EncodeBaseMesh(bad).ok());
  bad = f;
  for (Triangle& t : bad.triangles) t[1] = t[0];
  EXPECT_FALSE(EncodeBaseMesh(bad).ok());
}

TEST(BaseMeshCodec, DecoderRejectsTruncatedAndCorruptedStreams) {
  auto bytes = EncodeBaseMesh(MakeSeamTube(8, 4));
  ASSERT_TRUE(bytes.ok());
  for (size_t len = 0; len < bytes->size(); ++len) {
    EXPECT_FALSE(DecodeBaseMesh(std::string_view(bytes->data(), len)).ok()) << len;
  }
  std::mt19937 rng(5);
  int accepted = 0;
  for (int i = 0; i < 2000; ++i) {
    std::string damaged = *bytes;
    const int edits = 1 + static_cast<int>(rng() % 3);
    for (int e = 0; e < edits; ++e) damaged[rng() % damaged.size()] = static_cast<char>(rng());
    auto decoded = DecodeBaseMesh(damaged);
    if (decoded.ok()) {
      ++accepted;
      for (const Triangle& t : decoded->triangles) {
        for (uint32_t v : t) ASSERT_LT(v, decoded->positions.size());
      }
    }
  }
  std::cout << "[ corrupted BMSH ] " << accepted << " of 2000 decoded to a valid mesh\n";
}

// Sizes on the real sequences (frame 0), against the naive coding: 16-bit
// positions over the bounding box, 32-bit indices (and 16-bit UVs + 32-bit
// UV indices when present), zlib level 9.
size_t NaiveBytes(const Frame& f) {
  std::string raw;
  Vec3 lo = f.positions[0], hi = f.positions[0];
  for (const Vec3& p : f.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  auto put16 = [&raw](double v) {
    const uint16_t q = static_cast<uint16_t>(std::lround(std::clamp(v, 0.0, 1.0) * 65535));
    raw.append(reinterpret_cast<const char*>(&q), 2);
  };
  for (const Vec3& p : f.positions) {
    for (int a = 0; a < 3; ++a) put16((p[a] - lo[a]) / std::max(1e-30, hi[a] - lo[a]));
  }
  for (const Triangle& t : f.triangles) raw.append(reinterpret_cast<const char*>(t.data()), 12);
  for (const Vec2& uv : f.uvs) put16(uv.x()), put16(uv.y());
  for (const Triangle& t : f.uv_triangles) raw.append(reinterpret_cast<const char*>(t.data()), 12);
  uLongf n = compressBound(static_cast<uLong>(raw.size()));
  std::string z(n, '\0');
  compress2(reinterpret_cast<Bytef*>(z.data()), &n, reinterpret_cast<const Bytef*>(raw.data()),
            static_cast<uLong>(raw.size()), 9);
  return n;
}

TEST(BaseMeshCodec, SharedSequencesFrameZeroSizes) {
  const std::string root = AMRG_SHARED_DATA_DIR;
  int tested = 0;
  for (const char* name : {"samba", "samba_tvm", "cesiumman_walk", "cesiumman_walk_tvm"}) {
    const std::string path = root + "/" + name + "/frame_0000.obj.gz";
    if (!std::filesystem::exists(path)) continue;
    auto frame = ReadFrame(path);
    ASSERT_TRUE(frame.ok()) << frame.status().message();
    auto encoded = EncodeBaseMeshCanonical(*frame);
    ASSERT_TRUE(encoded.ok()) << encoded.status().message();
    const Frame& d = encoded->mesh;
    const size_t naive = NaiveBytes(*frame);
    std::cout << "[ " << name << " ] V=" << frame->positions.size() << " F=" << frame->triangles.size()
              << " UV=" << frame->uvs.size() << " -> Draco " << encoded->bytes.size() << " B (V=" << d.positions.size()
              << " F=" << d.triangles.size() << " UV=" << d.uvs.size() << "), naive 16-bit+32-bit+zlib " << naive
              << " B, ratio " << static_cast<double>(naive) / encoded->bytes.size() << "\n";
    EXPECT_LT(encoded->bytes.size(), naive / 3);
    EXPECT_LE(d.positions.size(), frame->positions.size() * 102 / 100) << "UV seams torn?";
    EXPECT_EQ(d.triangles.size(), frame->triangles.size());
    EXPECT_EQ(d.has_uvs(), frame->has_uvs());
    if (std::string(name) == "samba") {
      EXPECT_LT(encoded->bytes.size(), 100u * 1024);
    }
    // Sampled accuracy: every 97th decoded vertex lies within a step of an original.
    const double step = PositionStep(*frame, 14);
    for (size_t v = 0; v < d.positions.size(); v += 97) {
      double best = 1e300;
      for (const Vec3& p : frame->positions) best = std::min(best, (p - d.positions[v]).squaredNorm());
      EXPECT_LE(std::sqrt(best), 0.87 * step + 1e-6 * step) << name << " vertex " << v;
    }
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "no shared data under " << root;
}

}  // namespace
}  // namespace amrg

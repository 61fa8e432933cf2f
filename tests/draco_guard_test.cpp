// Bounded base-mesh decode (docs/HOSTILE_INPUT.md "Bounded decoding"): the
// Draco stream's counts checked before and while Draco runs, and the decode
// budget of DecodeBaseMesh / ReadContainer, at and one past each limit.
#include <gtest/gtest.h>

#include <chrono>
#include <string>

#include "amrg/container.h"
#include "codec_test_util.h"
#include "draco_guard.h"

namespace amrg {
namespace {

using testing::MakeSeamTube;

struct Stream {
  std::string bytes;  // the BMSH payload
  Frame mesh;         // its decode
  size_t draco = 0;   // payload offset of the Draco stream
};

size_t SkipVarint(const std::string& b, size_t pos) {
  while (static_cast<uint8_t>(b[pos]) & 0x80) ++pos;
  return pos + 1;
}

void PutVarint(std::string* out, uint64_t v) {
  for (; v >= 0x80; v >>= 7) out->push_back(static_cast<char>((v & 0x7F) | 0x80));
  out->push_back(static_cast<char>(v));
}

Stream Textured() {
  Stream s;
  auto encoded = EncodeBaseMeshCanonical(MakeSeamTube(24, 12));
  EXPECT_TRUE(encoded.ok()) << encoded.status().message();
  s.bytes = encoded->bytes;
  s.mesh = encoded->mesh;
  s.draco = SkipVarint(s.bytes, SkipVarint(s.bytes, SkipVarint(s.bytes, 3)));
  return s;
}

// The payload with the BMSH triangle count and the edgebreaker face count set to `triangles`.
std::string WithTriangles(const Stream& s, uint64_t triangles) {
  size_t pos = SkipVarint(s.bytes, 3);
  std::string out = s.bytes.substr(0, pos);
  PutVarint(&out, triangles);
  pos = SkipVarint(s.bytes, pos);
  out += s.bytes.substr(pos, s.draco + 12 - pos);  // UV count, Draco header, traverser
  pos = SkipVarint(s.bytes, s.draco + 12);          // encoded vertices
  out += s.bytes.substr(s.draco + 12, pos - s.draco - 12);
  PutVarint(&out, triangles);
  return out + s.bytes.substr(SkipVarint(s.bytes, pos));
}

TEST(BoundedBaseMesh, TheStreamDecodesAsBefore) {
  const Stream s = Textured();
  ASSERT_EQ(s.bytes.substr(s.draco, 5), "DRACO");
  auto decoded = DecodeBaseMesh(s.bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().message();
  EXPECT_EQ(decoded->positions, s.mesh.positions);
  EXPECT_EQ(decoded->uvs, s.mesh.uvs);
  EXPECT_EQ(decoded->triangles, s.mesh.triangles);
}

// Draco 1.5.5 resizes to the tex-coord orientation count it reads (up to
// 2^31: 256 MB and ~5 s). An int32 max written at every offset of the
// stream hits that count once; no offset may make the decode slow.
TEST(BoundedBaseMesh, NoForgedInt32InTheDracoStreamMakesTheDecodeSlow) {
  const Stream s = Textured();
  double worst = 0;
  int orientation_errors = 0;
  for (size_t at = s.draco; at + 4 <= s.bytes.size(); ++at) {
    std::string forged = s.bytes;
    for (int i = 0; i < 4; ++i) forged[at + i] = static_cast<char>(i == 3 ? 0x7f : 0xff);
    const auto start = std::chrono::steady_clock::now();
    auto decoded = DecodeBaseMesh(forged);
    worst = std::max(worst, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    if (!decoded.ok() && decoded.status().message().find("tex-coord orientation count") != std::string::npos) {
      ++orientation_errors;
      EXPECT_NE(decoded.status().message().find("payload offset"), std::string::npos);
    }
  }
  EXPECT_GE(orientation_errors, 1);
  EXPECT_LT(worst, 0.25) << "the slowest forged stream took " << worst << " s";
}

// Bytes of the Draco stream in a BMSH payload (after its three varints,
// whose lengths change with the counts written into them).
size_t DracoBytes(const std::string& payload) {
  return payload.size() - SkipVarint(payload, SkipVarint(payload, SkipVarint(payload, 3)));
}

TEST(BoundedBaseMesh, FaceCountsAtAndPastWhatTheStreamCanHold) {
  const Stream s = Textured();
  const DecodeBudget limits = DecodeBudget::FormatLimits();
  // Past: the BMSH prefix and Draco agree, but the stream is too short.
  uint64_t past = 0;
  std::string forged;
  for (int i = 0; i < 3; ++i) {  // the varints' lengths settle
    forged = WithTriangles(s, past);
    past = internal::MaxDracoTriangles(DracoBytes(forged)) + 1;
  }
  forged = WithTriangles(s, past);
  ASSERT_EQ(past, internal::MaxDracoTriangles(DracoBytes(forged)) + 1);
  auto over = DecodeBaseMesh(forged, limits);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.status().code(), StatusCode::kInvalidData);
  EXPECT_NE(over.status().message().find("may declare"), std::string::npos) << over.status().message();
  // At: the size check passes (Draco then finds the faces missing).
  const std::string at_stream = WithTriangles(s, past - 1);
  ASSERT_EQ(past - 1, internal::MaxDracoTriangles(DracoBytes(at_stream)));
  auto at = DecodeBaseMesh(at_stream, limits);
  ASSERT_FALSE(at.ok());
  EXPECT_EQ(at.status().message().find("may declare"), std::string::npos) << at.status().message();
}

TEST(DecodeBudget, BaseMeshCountsAtAndPastEachLimit) {
  const Stream s = Textured();
  const uint64_t v = s.mesh.positions.size(), f = s.mesh.triangles.size(), uv = s.mesh.uvs.size();
  auto check = [&](DecodeBudget b, const char* field, bool ok) {
    auto decoded = DecodeBaseMesh(s.bytes, b);
    EXPECT_EQ(decoded.ok(), ok) << field;
    if (!ok && !decoded.ok()) {
      EXPECT_EQ(decoded.status().code(), StatusCode::kResourceExhausted);
      EXPECT_NE(decoded.status().message().find(field), std::string::npos) << decoded.status().message();
    }
  };
  DecodeBudget b;
  b.max_vertices = v;
  check(b, "max_vertices", true);
  b.max_vertices = v - 1;
  check(b, "max_vertices", false);
  b = DecodeBudget();
  b.max_triangles = f;
  check(b, "max_triangles", true);
  b.max_triangles = f - 1;
  check(b, "max_triangles", false);
  b = DecodeBudget();
  b.max_memory_bytes = EstimateBaseMeshDecodeBytes(v, f, uv);
  check(b, "max_memory_bytes", true);
  b.max_memory_bytes -= 1;
  check(b, "max_memory_bytes", false);
}

TEST(DecodeBudget, FramesAndMemoryOfASequenceAtAndPastTheLimit) {
  auto bytes = WriteContainer(testing::MakeTestSequence());
  ASSERT_TRUE(bytes.ok()) << bytes.status().message();
  DecodeBudget b;
  b.max_frames = 5;
  EXPECT_TRUE(ReadContainer(*bytes, b).ok());
  b.max_frames = 4;
  auto over = ReadContainer(*bytes, b);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(over.status().message().find("max_frames 4"), std::string::npos) << over.status().message();
  EXPECT_NE(over.status().message().find("chunk HEAD #0"), std::string::npos) << over.status().message();
  // Memory: the second segment's base mesh no longer fits once the first is held.
  b = DecodeBudget();
  b.max_memory_bytes = 20000;
  auto small = ReadContainer(*bytes, b);
  ASSERT_FALSE(small.ok());
  EXPECT_NE(small.status().message().find("max_memory_bytes"), std::string::npos) << small.status().message();
  EXPECT_NE(small.status().message().find("chunk BMSH"), std::string::npos) << small.status().message();
}

// The smallest max_memory_bytes ReadContainer accepts `bytes` with.
uint64_t SmallestBudget(const std::string& bytes) {
  uint64_t lo = 0, hi = 1ull << 30;  // lo fails, hi passes
  DecodeBudget b;
  while (hi - lo > 1) {
    b.max_memory_bytes = lo + (hi - lo) / 2;
    (ReadContainer(bytes, b).ok() ? hi : lo) = b.max_memory_bytes;
  }
  return hi;
}

// A few kilobytes of TRCK or CORR can declare hundreds of megabytes of
// decoded data (1024 items per stream byte): what they would take counts
// against max_memory_bytes before they are decoded. Just under the smallest
// budget that reads the file, the chunk refused is the one decoded last.
TEST(DecodeBudget, TracksAndCorrectionsCountAgainstTheMemoryBudget) {
  EncodedSequence s = testing::MakeTestSequence(false);
  s.segments.resize(1);
  s.frame_names.clear();
  EncodedSegment& g = s.segments[0];
  const uint32_t frames = 20000;  // 6 nodes: 120 000 node-frames
  s.frame_count = g.frame_count = frames;
  auto tracks = QuantizeTracks(testing::MakeSmoothTracks(6, frames, /*rotations=*/true, 3));
  ASSERT_TRUE(tracks.ok()) << tracks.status().message();
  g.tracks = std::move(tracks).value();
  auto bytes = WriteContainer(s);
  ASSERT_TRUE(bytes.ok()) << bytes.status().message();
  uint64_t smallest = SmallestBudget(*bytes);
  EXPECT_GT(smallest, 120000u * 100) << "the tracks' ~113 bytes per node-frame are not counted";
  DecodeBudget b;
  b.max_memory_bytes = smallest - 1;
  auto over = ReadContainer(*bytes, b);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.status().code(), StatusCode::kResourceExhausted) << over.status().message();
  EXPECT_NE(over.status().message().find("chunk TRCK"), std::string::npos) << over.status().message();

  // Corrections: 12 bytes per vertex-frame, while the decoded tracks (57
  // bytes per node-frame) are held.
  VertexCorrections k;
  k.vertex_count = static_cast<uint32_t>(g.base_mesh.mesh.positions.size());
  k.frame_count = frames;
  k.steps.assign(frames, CorrectionSteps{1e-4, 1e-4});
  k.modes.assign(frames, 0);
  k.values.assign(uint64_t{k.vertex_count} * frames, {0, 0, 0});
  g.corrections = k;
  bytes = WriteContainer(s);
  ASSERT_TRUE(bytes.ok()) << bytes.status().message();
  const uint64_t with_corrections = SmallestBudget(*bytes);
  EXPECT_GE(with_corrections, k.values.size() * 12 + 120000u * 57);
  b.max_memory_bytes = with_corrections - 1;
  over = ReadContainer(*bytes, b);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.status().code(), StatusCode::kResourceExhausted) << over.status().message();
  EXPECT_NE(over.status().message().find("chunk CORA"), std::string::npos) << over.status().message();
}

}  // namespace
}  // namespace amrg

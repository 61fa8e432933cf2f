// Stage 6c's finer mesh: midpoint subdivision of a remeshed segment's base
// mesh, and the CORS (format 1.6) and CORW (1.7) chunks that carry
// corrections on it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <set>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/metrics.h"
#include "amrg/subdivision.h"
#include "amrg/synth.h"
#include "synth_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

// Two triangles sharing the edge 0–2, with per-corner UVs (a seam on 0–2:
// the two faces name different UVs there) and colours.
Frame Quad() {
  Frame f;
  f.positions = {Vec3(0, 0, 0), Vec3(2, 0, 0), Vec3(2, 2, 0), Vec3(0, 2, 0)};
  f.triangles = {{0, 1, 2}, {0, 2, 3}};
  f.uvs = {Vec2(0, 0), Vec2(1, 0), Vec2(1, 1), Vec2(0, 0.5), Vec2(0.5, 1), Vec2(0, 1)};
  f.uv_triangles = {{0, 1, 2}, {3, 4, 5}};
  f.colors = {{0, 0, 0}, {255, 0, 0}, {255, 255, 0}, {0, 0, 255}};
  return f;
}

Vec3 FaceNormal(const Frame& f, const Triangle& t) {
  return (f.positions[t[1]] - f.positions[t[0]]).cross(f.positions[t[2]] - f.positions[t[0]]);
}

TEST(Subdivision, EveryEdgeGetsOneMidpointAndEveryFaceFourChildrenOfItsOrientation) {
  const Frame quad = Quad();
  auto s = SubdivideMidpoint(quad);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->parents.size(), 5u) << "5 distinct edges, the shared one once";
  ASSERT_EQ(s->mesh.positions.size(), 9u);
  ASSERT_EQ(s->mesh.triangles.size(), 8u);
  // First appearance: (0,1), (1,2), (2,0) of face 0, then (2,3), (3,0).
  const std::array<uint32_t, 2> expected[] = {{0, 1}, {1, 2}, {0, 2}, {2, 3}, {0, 3}};
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(s->parents[i], expected[i]) << i;
    const auto [a, b] = s->parents[i];
    EXPECT_EQ(s->mesh.positions[4 + i], 0.5 * (quad.positions[a] + quad.positions[b])) << i;
  }
  for (size_t v = 0; v < 4; ++v) EXPECT_EQ(s->mesh.positions[v], quad.positions[v]) << "base vertices keep their index";
  double area = 0;
  for (size_t f = 0; f < 8; ++f) {
    const Vec3 n = FaceNormal(s->mesh, s->mesh.triangles[f]);
    EXPECT_GT(n.dot(FaceNormal(quad, quad.triangles[f / 4])), 0) << "child " << f << " keeps its parent's side";
    area += 0.5 * n.norm();
  }
  EXPECT_DOUBLE_EQ(area, 4.0);
  // Each parent face is covered by its four children: corners a, b, c each
  // in one corner child, the midpoints in three children each.
  for (size_t f = 0; f < 2; ++f) {
    std::multiset<uint32_t> corners;
    for (size_t k = 0; k < 4; ++k)
      for (uint32_t v : s->mesh.triangles[4 * f + k]) corners.insert(v);
    for (uint32_t v : quad.triangles[f]) EXPECT_EQ(corners.count(v), 1u) << "face " << f << " vertex " << v;
  }
  // The seam: the UVs of the shared edge are split on each side apart.
  ASSERT_EQ(s->mesh.uv_triangles.size(), 8u);
  EXPECT_EQ(s->mesh.uvs.size(), 6u + 6u) << "the two faces share no UV: 3 + 3 UV edges";
  EXPECT_EQ(s->mesh.uvs[6], Vec2(0.5, 0)) << "midpoint of UV 0–1";
  ASSERT_EQ(s->mesh.colors.size(), 9u);
  EXPECT_EQ(s->mesh.colors[4].r, 128) << "the rounded mean of 0 and 255";
  EXPECT_EQ(s->mesh.colors[4].g, 0);
}

TEST(Subdivision, TrianglesAloneAreTheMeshesAtEveryLevel) {
  const Frame quad = Quad();
  SkinBinding binding;
  binding.weight_one = 1000;
  binding.vertices.assign(4, {});
  for (auto& v : binding.vertices) v[0] = {0, 1000};
  for (uint32_t levels = 0; levels <= kMaxSubdivisionLevels; ++levels) {
    auto base = SubdivideBase(quad, binding, levels);
    ASSERT_TRUE(base.ok()) << base.status().ToString();
    size_t vertices = 0;
    auto triangles = SubdivideTriangles(quad.triangles, quad.positions.size(), levels, &vertices);
    ASSERT_TRUE(triangles.ok());
    EXPECT_EQ(*triangles, base->mesh.triangles) << levels;
    EXPECT_EQ(vertices, base->mesh.positions.size()) << levels;
    EXPECT_EQ(base->binding.vertices.size(), vertices) << levels;
    EXPECT_EQ(base->mesh.triangles.size(), quad.triangles.size() << (2 * levels));
  }
  EXPECT_FALSE(SubdivideBase(quad, binding, kMaxSubdivisionLevels + 1).ok());
  Frame broken = quad;
  broken.triangles[1][2] = 7;
  EXPECT_FALSE(SubdivideMidpoint(broken).ok()) << "an index out of range";
}

// A midpoint's influences: its parents' summed per node, the four largest
// (ties: the smaller node), weights > 0 summing to weight_one.
TEST(Subdivision, AMidpointsBindingIsItsParentsCombined) {
  SkinBinding binding;
  binding.weight_one = 1000;
  binding.vertices.resize(4);
  binding.vertices[0] = {{{5, 400}, {1, 300}, {2, 200}, {3, 100}}};
  binding.vertices[1] = {{{6, 500}, {1, 300}, {7, 199}, {8, 1}}};
  binding.vertices[2] = {};  // no influence
  binding.vertices[3] = {{{9, 1000}}};
  const SkinBinding out = SubdivideBinding(binding, {{0, 1}, {2, 3}, {2, 2}});
  ASSERT_EQ(out.vertices.size(), 7u);
  for (size_t v = 0; v < 4; ++v)
    for (int i = 0; i < SkinBinding::kMaxInfluences; ++i) {
      EXPECT_EQ(out.vertices[v][i].node, binding.vertices[v][i].node);
      EXPECT_EQ(out.vertices[v][i].weight, binding.vertices[v][i].weight);
    }
  // Summed: 1: 600, 6: 500, 5: 400, 2: 200, 7: 199, 3: 100, 8: 1; the four
  // largest rescaled from 1700 to 1000: 352, 294, 235, 117 (+2 to the first).
  const auto& m = out.vertices[4];
  EXPECT_EQ(m[0].node, 1u);
  EXPECT_EQ(m[1].node, 6u);
  EXPECT_EQ(m[2].node, 5u);
  EXPECT_EQ(m[3].node, 2u);
  EXPECT_EQ(m[0].weight + m[1].weight + m[2].weight + m[3].weight, 1000);
  EXPECT_EQ(m[1].weight, 294);
  EXPECT_EQ(m[3].weight, 117);
  EXPECT_EQ(out.vertices[5][0].node, 9u) << "a parent without influence adds nothing";
  EXPECT_EQ(out.vertices[5][0].weight, 1000);
  EXPECT_EQ(out.vertices[6][0].weight, 0) << "no influence from either parent: none";
  // weight_one 1: every rescaled weight floors to 0; the largest keeps it all.
  SkinBinding coarse;
  coarse.weight_one = 1;
  coarse.vertices = {{{{5, 1}}}, {{{6, 1}}}};
  const SkinBinding one = SubdivideBinding(coarse, {{0, 1}});
  EXPECT_EQ(one.vertices[2][0].node, 5u) << "equal weights: the smaller node";
  EXPECT_EQ(one.vertices[2][0].weight, 1);
  EXPECT_EQ(one.vertices[2][1].weight, 0);
}

// A remeshed figure of `frames` frames written to `dir` (20k triangles: fine
// enough that one tracked segment holds at the bound below).
StatusOr<std::vector<Frame>> WriteRemeshedFigure(int frames, const std::string& dir) {
  return test::WriteRemeshedFigure(frames, 20000, dir);
}

// At 0.2 % the base mesh's chords alone miss the bound on the generated
// figure (its frames become keyframes: 5 segments); subdivided once, one
// tracked segment holds every frame within it (proven by the encoder, and
// measured here with 100 000 samples), in fewer bytes. (At 0.3 % the base
// mesh alone holds since the measure is a proof rather than sampled at 0.8
// of the bound, and at 0.25 % since the surface corrections' normal step is
// a third of the bound, 2026-12-25.) The decoded frames have the subdivided mesh's
// vertices and faces; the pose layer alone has the base mesh's.
TEST(SubdividedCorrections, HoldTheBoundWhereTheBaseMeshsChordsMissIt) {
  constexpr double kBound = 0.2;
  test::TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = WriteRemeshedFigure(5, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions subdivided, plain;
  subdivided.max_error_pct = plain.max_error_pct = kBound;
  plain.subdivision_levels = 0;
  // Restarts where frames miss, not local patches (frame_patch_test.cpp):
  // on this figure, patches hold the base mesh's segment too.
  subdivided.local_patches = plain.local_patches = false;
  EncodeReport subdivided_report, plain_report;
  auto a = EncodeToBytes(frames_dir, subdivided, &subdivided_report);
  auto b = EncodeToBytes(frames_dir, plain, &plain_report);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_LT(subdivided_report.segments, plain_report.segments);
  EXPECT_LT(a->size(), b->size());
  auto decoded = ReadContainer(*a);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  ASSERT_TRUE(BindSegments(*decoded).ok());
  auto plain_decoded = ReadContainer(*b);
  ASSERT_TRUE(plain_decoded.ok()) << plain_decoded.status().ToString();
  auto subdivided_segments = [](const EncodedSequence& s) {
    return std::count_if(s.segments.begin(), s.segments.end(),
                         [](const EncodedSegment& g) { return g.subdivision_levels > 0; });
  };
  EXPECT_GT(subdivided_segments(*decoded), 0);
  EXPECT_EQ(subdivided_segments(*plain_decoded), 0);
  EvalOptions eval;
  eval.samples = 100000;
  for (uint32_t t = 0; t < decoded->frame_count; ++t) {
    auto frame = DecodeFrame(*decoded, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    auto error = CompareFrames((*seq)[t], *frame, eval);
    ASSERT_TRUE(error.ok());
    EXPECT_LE(error->hausdorff_pct, kBound) << "frame " << t;
    const EncodedSegment* seg = nullptr;
    for (const EncodedSegment& s : decoded->segments)
      if (t >= s.first_frame && t < s.first_frame + s.frame_count) seg = &s;
    ASSERT_NE(seg, nullptr);
    if (seg->subdivision_levels == 0) continue;
    EXPECT_EQ(frame->triangles.size(), seg->base_mesh.mesh.triangles.size() << (2 * seg->subdivision_levels));
    auto pose = DecodeFrame(*decoded, t, ReconstructMethod::kSkin, /*pose_only=*/true);
    ASSERT_TRUE(pose.ok());
    EXPECT_EQ(pose->positions.size(), seg->base_mesh.mesh.positions.size()) << "the pose layer: the base mesh";
  }
  std::printf("[ subdivided ] bound %.2f %%: %zu segments, %zu B; base mesh only: %zu segments, %zu B\n", kBound,
              subdivided_report.segments, a->size(), plain_report.segments, b->size());
}

// CORW's (1.7, what the encoder writes) and CORS's (1.6: the same segments,
// not welded) round trips, an older reader's view and damage: the same
// sequence back byte for byte; skipped as unknown, the pose layer; every
// truncation and every bad levels value refused with an error naming the
// chunk.
void CheckCorrectionsChunk(const std::string& bytes, const std::string& type) {
  SCOPED_TRACE(type);
  auto seq = ReadContainer(bytes);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  auto again = WriteContainer(*seq);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(*again, bytes) << "written back byte for byte";
  const std::string plain = test::WithoutFrameIndex(bytes);  // so that only the corrections chunk is wrong
  auto chunks = ListChunks(plain);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* chunk = nullptr;
  for (const ChunkInfo& c : *chunks)
    if (c.type == type) chunk = &c;
  ASSERT_NE(chunk, nullptr) << "no " << type << " chunk to damage";
  ASSERT_TRUE(ReadContainer(plain).ok());
  const std::string payload = plain.substr(chunk->offset + 8, chunk->length);
  ASSERT_EQ(payload[0], 1) << "one level";
  // The levels field (the payload's first byte), then truncations.
  for (uint8_t levels : {0, 2, 3, 0x80}) {
    std::string damaged = payload;
    damaged[0] = static_cast<char>(levels);
    auto read = ReadContainer(test::WithChunkPayload(plain, *chunk, damaged));
    ASSERT_FALSE(read.ok()) << "levels " << int(levels);
    EXPECT_NE(read.status().message().find(type), std::string::npos) << read.status().ToString();
  }
  // What an older reader sees: the chunk as an unknown one (here renamed),
  // kept aside; the segment decodes as its pose layer on the base mesh.
  {
    std::string renamed = plain;
    renamed.replace(chunk->offset, 4, "corx");
    auto unknown = ReadContainer(test::WithChunkPayload(renamed, *chunk, payload));
    ASSERT_TRUE(unknown.ok()) << unknown.status().ToString();
    ASSERT_TRUE(BindSegments(*unknown).ok());
    auto pose = ReadContainer(plain);
    ASSERT_TRUE(pose.ok() && BindSegments(*pose).ok());
    for (uint32_t t = 0; t < unknown->frame_count; ++t) {
      auto skipped = DecodeFrame(*unknown, t, ReconstructMethod::kSkin);
      auto pose_only = DecodeFrame(*pose, t, ReconstructMethod::kSkin, /*pose_only=*/true);
      ASSERT_TRUE(skipped.ok() && pose_only.ok());
      EXPECT_EQ(skipped->positions, pose_only->positions) << "frame " << t;
      EXPECT_EQ(skipped->triangles, pose_only->triangles) << "frame " << t;
    }
  }
  for (size_t keep = 0; keep < chunk->length; keep += std::max<size_t>(1, chunk->length / 97)) {
    auto read = ReadContainer(test::WithChunkPayload(plain, *chunk, payload.substr(0, keep)));
    ASSERT_FALSE(read.ok()) << "payload cut to " << keep << " of " << chunk->length;
    EXPECT_NE(read.status().message().find(type), std::string::npos) << read.status().ToString();
  }
}

TEST(SubdividedCorrections, RoundTripSkippedAsUnknownAndDamagedChunksRefused) {
  test::TempDir dir;
  const std::string frames_dir = dir.File("frames");
  ASSERT_TRUE(WriteRemeshedFigure(3, frames_dir).ok());
  EncoderOptions options;
  options.max_error_pct = 0.2;  // where the base mesh alone misses (above)
  options.local_patches = false;  // patches would hold the base mesh's segment (frame_patch_test.cpp)
  auto bytes = EncodeToBytes(frames_dir, options);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_EQ(test::CountChunks(*bytes, "CORS"), 0u) << "the encoder writes CORW since 1.7";
  CheckCorrectionsChunk(*bytes, "CORW");
  // The same segments unwelded: a 1.6 file's CORS.
  auto seq = ReadContainer(*bytes);
  ASSERT_TRUE(seq.ok());
  for (EncodedSegment& g : seq->segments) g.welded_corrections = false;
  auto unwelded = WriteContainer(*seq);
  ASSERT_TRUE(unwelded.ok()) << unwelded.status().ToString();
  CheckCorrectionsChunk(*unwelded, "CORS");
}

}  // namespace
}  // namespace amrg

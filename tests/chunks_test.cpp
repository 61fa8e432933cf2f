// Chunked encoding (docs/CHUNKS.md): EncoderOptions first_frame / last_frame
// / segment_every, the joiner (join.h) and amrg-cat.
//
//  - A one-process encode with segment_every N gives the same file, byte for
//    byte, as chunks encoded separately (each starting at a multiple of N)
//    and joined; every frame decodes the same from the joined file as from
//    its chunk. On a consistent figure and on a remeshed (tracked) one.
//  - Joins of parts that do not follow each other or disagree are refused
//    with one line naming the part; the CLI's exit codes.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/join.h"
#include "amrg/synth.h"
#include "cli_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

namespace fs = std::filesystem;
using test::Quote;
using test::ReadBytes;
using test::RunCli;
using test::RunResult;
using test::TempDir;
using test::WriteBytes;

// Consistent figures have two materials, each its own 16-pixel texture: a
// chunk takes them from the directory's frame 0.
std::string WriteFigure(const TempDir& dir, int frames, bool remesh) {
  SynthOptions synth;
  synth.frames = frames;
  synth.triangles = 2500;
  synth.remesh = remesh;
  synth.seed = 3;
  if (!remesh) {
    synth.texture = true;
    synth.materials = 2;
    synth.texture_size = 16;
  }
  const std::string frames_dir = dir.File("frames");
  test::WriteFigureFrames(frames_dir, synth);
  return frames_dir;
}

// Frames 0..4 and 9 remeshed, the others consistent (frames 10..11 need
// `frames` = 12): tracked segments, consistent runs and the lookahead frame
// meet at the chunk boundaries.
std::string WriteMixedFigure(const TempDir& dir) {
  const std::string remeshed = WriteFigure(dir, 10, true), consistent = dir.File("consistent");
  SynthOptions synth;
  synth.frames = 12;
  synth.triangles = 2500;
  synth.seed = 3;
  test::WriteFigureFrames(consistent, synth);
  const std::string mixed = dir.File("mixed");
  fs::create_directories(mixed);
  for (int t = 0; t < 12; ++t) {
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.obj", t);
    fs::copy_file((t < 5 || t == 9 ? remeshed : consistent) + name, mixed + name);
  }
  return mixed;
}

EncoderOptions ChunkOptions(uint32_t first, uint32_t last, uint32_t every) {
  EncoderOptions o;
  o.first_frame = first;
  o.last_frame = last;
  o.segment_every = every;
  o.tracked_error_samples = 0;  // a report only: the bytes do not depend on it
  o.fps = 25;
  return o;
}

std::string Encode(const std::string& frames, const EncoderOptions& options) {
  auto bytes = EncodeToBytes(frames, options);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

// `bind`: ready to decode (BindSegments); else as stored, to be written again.
EncodedSequence Read(const std::string& bytes, bool bind = true) {
  auto seq = ReadContainer(bytes);
  EXPECT_TRUE(seq.ok()) << seq.status().ToString();
  if (!seq.ok()) return {};
  if (bind) {
    EXPECT_TRUE(BindSegments(*seq).ok());
  }
  return std::move(seq).value();
}

std::string Write(const EncodedSequence& sequence) {
  auto bytes = WriteContainer(sequence);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

void ExpectSameFrame(const EncodedSequence& a, uint32_t ta, const EncodedSequence& b, uint32_t tb) {
  auto x = DecodeFrame(a, ta, ReconstructMethod::kSkin), y = DecodeFrame(b, tb, ReconstructMethod::kSkin);
  ASSERT_TRUE(x.ok() && y.ok());
  ASSERT_EQ(x->positions.size(), y->positions.size()) << "frame " << ta;
  ASSERT_EQ(x->triangles, y->triangles) << "frame " << ta;
  for (size_t v = 0; v < x->positions.size(); ++v) ASSERT_EQ(x->positions[v], y->positions[v]) << "frame " << ta;
}

// Encodes the figure whole (segment_every `every`) and as the chunks
// [bounds[k], bounds[k+1]), joins them, and checks the key property.
void CheckChunkedEqualsWhole(const TempDir& dir, const std::string& frames_dir, int frames, uint32_t every,
                             const std::vector<uint32_t>& bounds) {
  const std::string whole = Encode(frames_dir, ChunkOptions(0, EncoderOptions::kLastFrame, every));
  ASSERT_FALSE(whole.empty());
  const EncodedSequence whole_seq = Read(whole);
  EXPECT_EQ(whole_seq.materials.size(), whole_seq.texture ? 2u : 0u);
  // A segment starts at every multiple of `every`.
  std::vector<uint32_t> starts;
  for (const EncodedSegment& s : whole_seq.segments) starts.push_back(s.first_frame);
  for (uint32_t f = 0; f < static_cast<uint32_t>(frames); f += every)
    EXPECT_NE(std::find(starts.begin(), starts.end(), f), starts.end()) << "no segment starts at frame " << f;

  std::vector<std::string> paths;
  std::vector<EncodedSequence> chunks;
  for (size_t k = 0; k + 1 < bounds.size(); ++k) {
    const std::string bytes = Encode(frames_dir, ChunkOptions(bounds[k], bounds[k + 1] - 1, every));
    ASSERT_FALSE(bytes.empty());
    paths.push_back(dir.File("chunk" + std::to_string(k) + ".amrg"));
    WriteBytes(paths.back(), bytes);
    chunks.push_back(Read(bytes));
    auto first = SequenceFirstFrame(chunks.back());
    ASSERT_TRUE(first.ok());
    EXPECT_EQ(*first, bounds[k]);
    EXPECT_EQ(chunks.back().frame_count, bounds[k + 1] - bounds[k]);
    EXPECT_EQ(chunks.back().frame_names.front(), whole_seq.frame_names[bounds[k]]) << "the directory's names";
  }
  auto joined = JoinFiles(paths);
  ASSERT_TRUE(joined.ok()) << joined.status().ToString();
  EXPECT_TRUE(*joined == whole) << "the joined chunks are not the one-process encode (" << joined->size() << " vs "
                                << whole.size() << " bytes)";
  if (paths.size() >= 3) {  // joins join again: the later chunks first, then the first with them
    auto tail = JoinFiles(std::vector<std::string>(paths.begin() + 1, paths.end()));
    ASSERT_TRUE(tail.ok()) << tail.status().ToString();
    WriteBytes(dir.File("tail.amrg"), *tail);
    auto nested = JoinFiles({paths[0], dir.File("tail.amrg")});
    ASSERT_TRUE(nested.ok()) << nested.status().ToString();
    EXPECT_TRUE(*nested == whole) << "a join of a join is not the one-process encode";
  }
  const EncodedSequence joined_seq = Read(*joined);
  std::string difference;
  EXPECT_TRUE(Equal(joined_seq, whole_seq, &difference)) << difference;
  ASSERT_EQ(joined_seq.frame_count, static_cast<uint32_t>(frames));
  for (size_t k = 0; k < chunks.size(); ++k)
    for (uint32_t t = 0; t < chunks[k].frame_count; ++t) ExpectSameFrame(joined_seq, bounds[k] + t, chunks[k], t);
}

TEST(Chunks, ConsistentFigureChunkedAndJoinedIsTheOneProcessEncode) {
  // Chunks of one and of two segment intervals: [0,3], [4,11].
  TempDir dir;
  CheckChunkedEqualsWhole(dir, WriteFigure(dir, 12, /*remesh=*/false), 12, 4, {0, 4, 12});
}

TEST(Chunks, RemeshedFigureChunkedAndJoinedIsTheOneProcessEncode) {
  TempDir dir;
  CheckChunkedEqualsWhole(dir, WriteFigure(dir, 9, /*remesh=*/true), 9, 3, {0, 3, 6, 9});
}

TEST(Chunks, MixedFigureChunkedAndJoinedIsTheOneProcessEncode) {
  TempDir dir;
  const std::string mixed = WriteMixedFigure(dir);
  CheckChunkedEqualsWhole(dir, mixed, 12, 3, {0, 3, 6, 9, 12});
  CheckChunkedEqualsWhole(dir, mixed, 12, 4, {0, 8, 12});
}

TEST(Chunks, AChunkTakesTheTexturesOfTheDirectorysFirstFrame) {
  // Frames 4.. name another MTL, whose materials swap the two textures: the
  // whole sequence stores frame 0's, and so must the chunk that starts at 4.
  TempDir dir;
  const std::string frames = WriteFigure(dir, 8, /*remesh=*/false);
  std::string mtl = ReadBytes(frames + "/figure.mtl");
  const size_t t0 = mtl.find("figure_texture_0.png"), t1 = mtl.find("figure_texture_1.png");
  ASSERT_TRUE(t0 != std::string::npos && t1 != std::string::npos);
  std::swap(mtl[t0 + 15], mtl[t1 + 15]);
  WriteBytes(frames + "/late.mtl", mtl);
  for (int t = 4; t < 8; ++t) {
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.obj", t);
    std::string obj = ReadBytes(frames + name);
    const size_t at = obj.find("mtllib figure.mtl");
    ASSERT_NE(at, std::string::npos);
    WriteBytes(frames + name, obj.replace(at, 17, "mtllib late.mtl"));
  }
  CheckChunkedEqualsWhole(dir, frames, 8, 4, {0, 4, 8});
}

TEST(Chunks, WithoutSegmentEveryAConsistentFigureIsOneSegment) {
  // The control of the test above: the cuts come from segment_every.
  TempDir dir;
  const EncodedSequence seq = Read(Encode(WriteFigure(dir, 8, false), ChunkOptions(0, EncoderOptions::kLastFrame, 0)));
  EXPECT_EQ(seq.segments.size(), 1u);
  auto first = SequenceFirstFrame(seq);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(*first, 0u);
  EXPECT_TRUE(seq.extra_chunks.empty()) << "a file that starts at frame 0 records nothing";
}

TEST(Chunks, RangeOutsideTheDirectoryIsRefused) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, 4, false);
  for (auto [a, b] : {std::pair<uint32_t, uint32_t>{2, 4}, {4, 4}, {3, 2}}) {
    auto bytes = EncodeToBytes(frames, ChunkOptions(a, b, 0));
    ASSERT_FALSE(bytes.ok()) << a << ":" << b;
    EXPECT_EQ(bytes.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(bytes.status().message().find("< 4"), std::string::npos) << bytes.status().message();
  }
}

TEST(Chunks, FirstFrameRecordRoundTripsAndMalformedOnesAreErrors) {
  EncodedSequence s;
  s.extra_chunks.push_back(ExtraChunk{"xMET", "other"});
  SetSequenceFirstFrame(&s, 300);
  ASSERT_EQ(s.extra_chunks.size(), 2u);
  EXPECT_EQ(s.extra_chunks[0].payload, std::string("\xac\x02", 2)) << "VARUI 300";
  EXPECT_EQ(*SequenceFirstFrame(s), 300u);
  SetSequenceFirstFrame(&s, 7);
  EXPECT_EQ(*SequenceFirstFrame(s), 7u);
  SetSequenceFirstFrame(&s, 0);
  ASSERT_EQ(s.extra_chunks.size(), 1u) << "0 is recorded by no chunk";
  for (const std::string& payload : {std::string(), std::string("\x80", 1), std::string("\x05\x00", 2),
                                     std::string("\x80\x80\x80\x01", 4)}) {
    EncodedSequence bad;
    bad.extra_chunks.push_back(ExtraChunk{kFirstFrameChunk, payload});
    auto first = SequenceFirstFrame(bad);
    EXPECT_FALSE(first.ok()) << "payload of " << payload.size() << " bytes";
    EXPECT_EQ(first.status().code(), StatusCode::kInvalidData);
  }
  EncodedSequence twice;
  twice.extra_chunks = {ExtraChunk{kFirstFrameChunk, "\x01"}, ExtraChunk{kFirstFrameChunk, "\x02"}};
  EXPECT_FALSE(SequenceFirstFrame(twice).ok());
}

// Joins refused: the chunks of a small figure, edited.
class ChunkJoin : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    TempDir dir;
    const std::string frames = WriteFigure(dir, 8, false);
    a_ = new EncodedSequence(Read(Encode(frames, ChunkOptions(0, 3, 4)), /*bind=*/false));
    b_ = new EncodedSequence(Read(Encode(frames, ChunkOptions(4, 7, 4)), /*bind=*/false));
  }
  static void TearDownTestSuite() {
    delete a_;
    delete b_;
  }
  // The error of joining a_ then `b`, "" when it joins.
  static std::string JoinError(const EncodedSequence& b) {
    SequenceJoiner joiner;
    EXPECT_TRUE(joiner.Append("a.amrg", Write(*a_)).ok());
    const std::string b_bytes = Write(b);
    const Status status = joiner.Append("b.amrg", b_bytes);
    if (status.ok()) return "";
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(status.message().find('\n'), std::string::npos) << "one line";
    return status.message();
  }
  static EncodedSequence* a_;
  static EncodedSequence* b_;
};
EncodedSequence* ChunkJoin::a_ = nullptr;
EncodedSequence* ChunkJoin::b_ = nullptr;

TEST_F(ChunkJoin, FollowingChunksJoin) {
  EXPECT_EQ(JoinError(*b_), "");
  SequenceJoiner joiner;
  ASSERT_TRUE(joiner.Append("b.amrg", Write(*b_)).ok());
  JoinReport report;
  auto alone = joiner.Finish(&report);
  ASSERT_TRUE(alone.ok());
  EXPECT_EQ(*alone, Write(*b_)) << "one part joins to itself";
  EXPECT_EQ(report.first_frame, 4u) << "a join that starts later keeps its first frame";
  EXPECT_EQ(report.frame_count, 4u);
}

TEST_F(ChunkJoin, GapIsRefused) {
  EncodedSequence b = *b_;
  SetSequenceFirstFrame(&b, 6);
  EXPECT_EQ(JoinError(b), "b.amrg starts at frame 6 but a.amrg ends at frame 3 (a gap of 2 frames)");
}

TEST_F(ChunkJoin, OverlapIsRefused) {
  EncodedSequence b = *b_;
  SetSequenceFirstFrame(&b, 2);
  EXPECT_EQ(JoinError(b), "b.amrg starts at frame 2 but a.amrg ends at frame 3 (an overlap of 2 frames)");
  EXPECT_NE(JoinError(*a_).find("an overlap of 4 frames"), std::string::npos) << "a file joined to itself";
}

TEST_F(ChunkJoin, DifferentFpsIsRefused) {
  EncodedSequence b = *b_;
  b.fps = 30;
  EXPECT_EQ(JoinError(b), "b.amrg: fps 30 differs from 25 (a.amrg)");
}

TEST_F(ChunkJoin, DifferentTextureIsRefused) {
  ASSERT_TRUE(b_->texture.has_value());
  ASSERT_EQ(b_->extra_textures.size(), 1u);
  EncodedSequence b = *b_;
  b.texture->bytes[b.texture->bytes.size() / 2] ^= 1;
  EXPECT_EQ(JoinError(b), "b.amrg: texture.bytes differs from a.amrg's");
  b = *b_;
  b.extra_textures[0].bytes += "x";
  EXPECT_EQ(JoinError(b), "b.amrg: extra_textures[0].bytes differs from a.amrg's");
  b = *b_;
  b.materials.clear();  // a file without materials has no extra textures, and then one texture or none
  b.extra_textures.clear();
  b.texture.reset();
  for (EncodedSegment& seg : b.segments) seg.base_mesh.face_materials.clear();
  EXPECT_EQ(JoinError(b), "b.amrg: texture differs from a.amrg's");
}

TEST_F(ChunkJoin, ADamagedPartIsRefusedAndNothingOfItAdded) {
  SequenceJoiner joiner;
  ASSERT_TRUE(joiner.Append("a.amrg", Write(*a_)).ok());
  std::string damaged = Write(*b_);
  damaged[damaged.size() / 2] ^= 0x10;
  const Status status = joiner.Append("b.amrg", damaged);
  EXPECT_EQ(status.code(), StatusCode::kInvalidData);
  EXPECT_EQ(status.message().rfind("b.amrg: ", 0), 0u) << status.message();
  ASSERT_TRUE(joiner.Append("b.amrg", Write(*b_)).ok()) << "the joiner is as before the damaged part";
  auto joined = joiner.Finish();
  ASSERT_TRUE(joined.ok());
  auto seq = ReadContainer(*joined);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EXPECT_EQ(seq->frame_count, 8u);
}

TEST_F(ChunkJoin, DifferentMaterialsAreRefused) {
  EncodedSequence b = *b_;
  b.materials = {EncodedMaterial{"skin", kInvalidIndex}, EncodedMaterial{"cloth", kInvalidIndex}};
  EXPECT_NE(JoinError(b).find("b.amrg: materials"), std::string::npos) << JoinError(b);
}

TEST_F(ChunkJoin, MissingFrameNamesAreRefused) {
  EncodedSequence b = *b_;
  b.frame_names.clear();
  EXPECT_EQ(JoinError(b), "b.amrg has no frame names but a.amrg has");
}

TEST(ChunksCli, EncodeChunksThenCatExitCodes) {
  if (!test::ToolsBuilt({"amrg-encode", "amrg-cat"})) GTEST_SKIP() << "amrg-encode / amrg-cat not built";
  TempDir dir;
  const std::string frames = WriteFigure(dir, 6, false);
  const std::string a = dir.File("a.amrg"), b = dir.File("b.amrg"), all = dir.File("all.amrg"),
                    whole = dir.File("whole.amrg");
  const std::string common = " --segment-every 3 --measure-samples 0 -q ";
  RunResult r = RunCli("amrg-encode", Quote(frames) + " --frames 0:2" + common + "-o " + Quote(a), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r;
  r = RunCli("amrg-encode", Quote(frames) + " --frames 3:5" + common + "-o " + Quote(b), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r;
  r = RunCli("amrg-encode", Quote(frames) + common + "-o " + Quote(whole), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r;
  for (const char* bad : {"4:3", "0:6", "x", "1", "-1:2", "1:2:3"}) {
    r = RunCli("amrg-encode", Quote(frames) + " --frames " + bad + " -o " + Quote(dir.File("bad.amrg")), dir.path());
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r;
    EXPECT_TRUE(r.one_error_line()) << r;
  }
  EXPECT_FALSE(fs::exists(dir.File("bad.amrg")));

  r = RunCli("amrg-cat", Quote(a) + " " + Quote(b) + " -o " + Quote(all), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(ReadBytes(all), ReadBytes(whole));
  EXPECT_NE(r.out.find("frames 0..5"), std::string::npos) << r;

  r = RunCli("amrg-cat", Quote(a) + " " + Quote(b) + " -o " + Quote(all), dir.path());
  EXPECT_EQ(r.exit_code, 2) << "no overwrite without --force: " << r;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r;
  r = RunCli("amrg-cat", Quote(a) + " " + Quote(b) + " -o " + Quote(all) + " --force", dir.path());
  EXPECT_EQ(r.exit_code, 0) << r;

  const std::string bad = dir.File("bad.amrg");
  r = RunCli("amrg-cat", Quote(b) + " " + Quote(a) + " -o " + Quote(bad), dir.path());
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(r.one_error_line()) << r;
  EXPECT_NE(r.err.find("a.amrg starts at frame 0"), std::string::npos) << r;
  r = RunCli("amrg-cat", Quote(a) + " " + Quote(a) + " -o " + Quote(bad), dir.path());
  EXPECT_EQ(r.exit_code, 2) << r;
  WriteBytes(dir.File("broken.amrg"), ReadBytes(b).substr(0, 100));
  r = RunCli("amrg-cat", Quote(a) + " " + Quote(dir.File("broken.amrg")) + " -o " + Quote(bad), dir.path());
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("broken.amrg"), std::string::npos) << r;
  EXPECT_FALSE(fs::exists(bad)) << "nothing written after a refused join";
}

}  // namespace
}  // namespace amrg

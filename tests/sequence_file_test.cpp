// Random access (include/amrg/sequence_file.h) and the frame index (FIDX,
// format 1.3):
//  - every file the writer makes has an index that locates each SEGM chunk,
//    and a segment read alone is the one ReadContainer reads;
//  - reading the last segment reads only the file's ends, its sequence
//    chunks and that segment's bytes;
//  - 1.2 files (no index) are located by walking their chunk headers;
//  - an index that disagrees with the file, a misplaced one, a damaged one
//    and a truncated file are refused by both readers;
//  - amrg-decode --frames writes the frames a whole decode writes.
#include <gtest/gtest.h>
#include <zlib.h>

#include <filesystem>
#include <functional>
#include <string>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/sequence_file.h"
#include "amrg/synth.h"
#include "amrg/version.h"
#include "cli_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

using test::Quote;
using test::ReadBytes;
using test::RunCli;
using test::TempDir;
using test::WriteBytes;

// A consistent textured figure in `segments` segments of 6 frames.
std::string EncodeFigure(const TempDir& dir, int segments, bool remesh = false) {
  SynthOptions synth;
  synth.frames = 6 * segments;
  synth.triangles = 2000;
  synth.remesh = remesh;
  synth.texture = !remesh;
  synth.texture_size = 16;
  synth.seed = 5;
  const std::string frames = dir.File(remesh ? "remeshed" : "frames");
  test::WriteFigureFrames(frames, synth);
  EncoderOptions options;
  options.segment_every = 6;
  options.restart_where_bound_missed = false;  // the segments as cut, whatever the bound
  auto bytes = EncodeToBytes(frames, options);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

std::vector<ChunkInfo> Chunks(const std::string& bytes) {
  auto chunks = ListChunks(bytes);
  EXPECT_TRUE(chunks.ok()) << chunks.status().ToString();
  return chunks.ok() ? *chunks : std::vector<ChunkInfo>();
}

void PutU32(std::string* b, size_t pos, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*b)[pos + i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

// Recomputes the CRC of the chunk at `offset` (a forged but well-framed chunk).
void FixCrc(std::string* b, const ChunkInfo& c) {
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(b->data() + c.offset), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(b->data() + c.offset + 8), c.length);
  PutU32(b, c.offset + 8 + c.length, static_cast<uint32_t>(crc));
}

void ExpectSameSegment(const EncodedSegment& alone, const EncodedSegment& whole) {
  EncodedSequence a, b;
  a.segments.push_back(alone);
  b.segments.push_back(whole);
  std::string difference;
  EXPECT_TRUE(Equal(a, b, &difference)) << difference;
}

TEST(SequenceFile, TheIndexLocatesEverySegmentAndASegmentAloneIsReadContainersSegment) {
  TempDir dir;
  for (bool remesh : {false, true}) {
    const std::string bytes = EncodeFigure(dir, 4, remesh);
    ASSERT_EQ(static_cast<uint8_t>(bytes[9]), kFormatMinor);
    auto whole = ReadContainer(bytes);
    ASSERT_TRUE(whole.ok()) << whole.status().ToString();
    ASSERT_EQ(whole->segments.size(), 4u);
    std::vector<uint64_t> segm;
    for (const ChunkInfo& c : Chunks(bytes))
      if (c.type == "SEGM") segm.push_back(c.offset);
    const std::vector<ChunkInfo> chunks = Chunks(bytes);
    ASSERT_GE(chunks.size(), 2u);
    EXPECT_EQ(chunks[chunks.size() - 2].type, "FIDX");

    auto file = SequenceFile::OpenBytes(bytes);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    EXPECT_TRUE((*file)->indexed());
    EXPECT_EQ((*file)->sequence().frame_names, whole->frame_names);
    EXPECT_EQ((*file)->sequence().texture.has_value(), whole->texture.has_value());
    ASSERT_EQ((*file)->segments().size(), 4u);
    for (uint32_t k = 0; k < 4; ++k) {
      const SegmentLocation& l = (*file)->segments()[k];
      EXPECT_EQ(l.offset, segm[k]);
      EXPECT_EQ(l.first_frame, whole->segments[k].first_frame);
      EXPECT_EQ(l.frame_count, whole->segments[k].frame_count);
      EXPECT_EQ((*file)->SegmentOfFrame(l.first_frame), k);
      EXPECT_EQ((*file)->SegmentOfFrame(l.first_frame + l.frame_count - 1), k);
      auto segment = (*file)->ReadSegment(k);
      ASSERT_TRUE(segment.ok()) << segment.status().ToString();
      ExpectSameSegment(*segment, whole->segments[k]);
    }
    EXPECT_FALSE((*file)->ReadSegment(4).ok());
  }
}

TEST(SequenceFile, ReadingTheLastSegmentReadsOnlyItsBytesAndTheFilesEnds) {
  TempDir dir;
  const std::string bytes = EncodeFigure(dir, 6);
  const std::string path = dir.File("seq.amrg");
  WriteBytes(path, bytes);
  auto file = SequenceFile::Open(path);
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  const uint64_t opened = (*file)->bytes_read();
  const std::vector<SegmentLocation>& at = (*file)->segments();
  // The sequence chunks (HEAD, the texture), the index and END, and a few
  // 8-byte reads: less than the first segment's offset plus the index.
  EXPECT_LT(opened, at.front().offset + 200);
  ASSERT_TRUE((*file)->ReadSegment(5).ok());
  EXPECT_EQ((*file)->bytes_read() - opened, at[5].bytes);
  EXPECT_LT((*file)->bytes_read(), bytes.size() / 2);
}

TEST(SequenceFile, FilesWithoutAnIndexAreLocatedByWalkingTheirChunks) {
  constexpr int kFirstMinorWithFrameIndex = 3;  // FIDX came with 1.3
  for (int minor = 0; minor < kFirstMinorWithFrameIndex; ++minor) {
    const std::string path = std::string(AMRG_SOURCE_DIR) + "/tests/golden/v1." + std::to_string(minor) +
                             "/figure_4f.amrg";
    const std::string bytes = ReadBytes(path);
    ASSERT_FALSE(bytes.empty()) << path;
    auto whole = ReadContainer(bytes);
    ASSERT_TRUE(whole.ok()) << whole.status().ToString();
    auto file = SequenceFile::Open(path);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    EXPECT_FALSE((*file)->indexed()) << path;
    ASSERT_EQ((*file)->segments().size(), whole->segments.size());
    for (uint32_t k = 0; k < whole->segments.size(); ++k) {
      auto segment = (*file)->ReadSegment(k);
      ASSERT_TRUE(segment.ok()) << segment.status().ToString();
      ExpectSameSegment(*segment, whole->segments[k]);
    }
  }
}

TEST(SequenceFile, AGzipFileIsReadFromMemory) {
  TempDir dir;
  const std::string bytes = EncodeFigure(dir, 2);
  const std::string path = dir.File("seq.amrg.gz");
  gzFile gz = gzopen(path.c_str(), "wb");
  ASSERT_NE(gz, nullptr);
  ASSERT_EQ(gzwrite(gz, bytes.data(), static_cast<unsigned>(bytes.size())), static_cast<int>(bytes.size()));
  ASSERT_EQ(gzclose(gz), Z_OK);
  auto file = SequenceFile::Open(path);
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_TRUE((*file)->indexed());
  EXPECT_TRUE((*file)->ReadSegment(1).ok());
}

// 8 MB of zeros in 8 KB of gzip: refused by the budget while it inflates,
// by the container once it fits.
TEST(SequenceFile, AGzipFileBeyondTheBudgetIsRefusedWhileItInflates) {
  TempDir dir;
  const std::string path = dir.File("bomb.amrg.gz");
  gzFile gz = gzopen(path.c_str(), "wb9");
  ASSERT_NE(gz, nullptr);
  const std::string zeros(1 << 20, '\0');
  for (int i = 0; i < 8; ++i) ASSERT_EQ(gzwrite(gz, zeros.data(), static_cast<unsigned>(zeros.size())), 1 << 20);
  ASSERT_EQ(gzclose(gz), Z_OK);
  DecodeBudget budget;
  budget.max_memory_bytes = 1 << 20;
  auto small = SequenceFile::Open(path, budget);
  ASSERT_FALSE(small.ok());
  EXPECT_EQ(small.status().code(), StatusCode::kResourceExhausted) << small.status().ToString();
  EXPECT_NE(small.status().message().find("max_memory_bytes"), std::string::npos) << small.status().ToString();
  auto large = SequenceFile::Open(path);
  ASSERT_FALSE(large.ok());
  EXPECT_EQ(large.status().code(), StatusCode::kInvalidData) << large.status().ToString();
  if (!test::ToolsBuilt()) return;
  const test::RunResult r = RunCli("amrg-decode", "--max-memory-mb 1 -o " + Quote(dir.File("out")) + " " + Quote(path),
                                   dir.path());
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(r.one_error_line()) << r;
  EXPECT_FALSE(std::filesystem::exists(dir.File("out")));
}

// Each forgery has a valid CRC: only the index's own checks can catch it.
TEST(SequenceFile, AnIndexThatDisagreesWithTheFileIsRefusedByBothReaders) {
  TempDir dir;
  const std::string good = EncodeFigure(dir, 3);
  const std::vector<ChunkInfo> chunks = Chunks(good);
  const ChunkInfo fidx = chunks[chunks.size() - 2];
  ASSERT_EQ(fidx.type, "FIDX");
  // Payload: segment count, first offset, (frames, bytes) x 3, trailer. The
  // second segment's frame count is byte 4 (each VARUI here is one or two
  // bytes: the counts are < 128, the first offset and sizes take two or three).
  std::string payload = good.substr(fidx.offset + 8, fidx.length);
  struct Forgery {
    const char* what;
    std::function<void(std::string*)> change;
  };
  const Forgery forgeries[] = {
      {"segment count", [](std::string* p) { (*p)[0] = 2; }},
      {"trailer", [](std::string* p) { (*p)[p->size() - 4] ^= 1; }},
      {"first frame count", [&](std::string* p) {
         // The byte after the first offset's VARUI.
         size_t i = 1;
         while (static_cast<uint8_t>((*p)[i]) & 0x80) ++i;
         (*p)[i + 1] = 5;
       }},
      {"first segment's bytes", [&](std::string* p) {
         size_t i = 1;
         while (static_cast<uint8_t>((*p)[i]) & 0x80) ++i;
         (*p)[i + 2] ^= 4;  // the low byte of a size of more than one byte
       }},
  };
  for (const Forgery& f : forgeries) {
    std::string bytes = good;
    std::string forged = payload;
    f.change(&forged);
    bytes.replace(fidx.offset + 8, fidx.length, forged);
    FixCrc(&bytes, fidx);
    EXPECT_FALSE(ReadContainer(bytes).ok()) << f.what;
    auto file = SequenceFile::OpenBytes(bytes);
    bool refused = !file.ok();
    for (uint32_t k = 0; file.ok() && k < (*file)->segments().size(); ++k) refused |= !(*file)->ReadSegment(k).ok();
    EXPECT_TRUE(refused) << f.what;
  }
}

TEST(SequenceFile, AnIndexAnywhereButBeforeEndIsRefused) {
  TempDir dir;
  const std::string good = EncodeFigure(dir, 2);
  const std::vector<ChunkInfo> chunks = Chunks(good);
  const ChunkInfo fidx = chunks[chunks.size() - 2];
  const std::string index_chunk = good.substr(fidx.offset, 12 + fidx.length);
  // An unknown chunk between FIDX and END.
  std::string after = good;
  after.insert(fidx.offset + 12 + fidx.length, std::string("xtra\0\0\0\0\0\0\0\0", 12));
  {
    const std::vector<ChunkInfo> listed = Chunks(after);
    ASSERT_EQ(listed[listed.size() - 2].type, "xtra");
    FixCrc(&after, listed[listed.size() - 2]);
  }
  auto read = ReadContainer(after);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("last chunk before END"), std::string::npos) << read.status().ToString();
  // Two indexes.
  std::string twice = good;
  twice.insert(fidx.offset, index_chunk);
  EXPECT_FALSE(ReadContainer(twice).ok());
  EXPECT_FALSE(SequenceFile::OpenBytes(twice).ok());
}

TEST(SequenceFile, DamagedAndTruncatedFilesAreRefused) {
  TempDir dir;
  const std::string good = EncodeFigure(dir, 2);
  const std::vector<ChunkInfo> chunks = Chunks(good);
  const ChunkInfo fidx = chunks[chunks.size() - 2];
  std::string damaged = good;
  damaged[fidx.offset + 9] ^= 0x10;  // in the payload: CRC mismatch
  auto opened = SequenceFile::OpenBytes(damaged);
  ASSERT_FALSE(opened.ok());
  EXPECT_EQ(opened.status().code(), StatusCode::kInvalidData);
  for (size_t cut : {size_t{0}, size_t{5}, size_t{12}, size_t{30}, good.size() / 2, good.size() - 13,
                     good.size() - 1}) {
    auto file = SequenceFile::OpenBytes(good.substr(0, cut));
    EXPECT_FALSE(file.ok()) << "cut at " << cut;
  }
  // A damaged segment is found when it is read, not before.
  std::string bad_segment = good;
  bad_segment[(*SequenceFile::OpenBytes(good))->segments()[1].offset + 20] ^= 0x01;
  auto file = SequenceFile::OpenBytes(bad_segment);
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_TRUE((*file)->ReadSegment(0).ok());
  EXPECT_FALSE((*file)->ReadSegment(1).ok());
}

// amrg-encode's path: segments spilled to an unnamed file, then assembled.
TEST(SequenceFile, EncodeToFileWritesEncodeToBytesBytesAndLeavesNothingElse) {
  TempDir dir;
  SynthOptions synth;
  synth.frames = 14;
  synth.triangles = 2000;
  synth.texture = true;
  synth.texture_size = 16;
  const std::string frames = dir.File("frames");
  test::WriteFigureFrames(frames, synth);
  EncoderOptions options;
  options.segment_every = 5;
  options.tracked_error_samples = 0;
  EncodeReport in_memory, on_disk;
  auto bytes = EncodeToBytes(frames, options, &in_memory);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const std::string out_dir = dir.File("out");
  std::filesystem::create_directories(out_dir);
  const std::string path = out_dir + "/seq.amrg";
  ASSERT_TRUE(EncodeToFile(frames, path, options, &on_disk).ok());
  EXPECT_TRUE(ReadBytes(path) == *bytes);
  EXPECT_EQ(test::ListNames(out_dir), std::vector<std::string>{"seq.amrg"});
  EXPECT_EQ(on_disk.bytes_total, bytes->size());
  EXPECT_EQ(on_disk.bytes_tracks, in_memory.bytes_tracks);
  EXPECT_EQ(on_disk.bytes_corrections, in_memory.bytes_corrections);
  EXPECT_EQ(on_disk.bytes_base_mesh, in_memory.bytes_base_mesh);
  EXPECT_EQ(on_disk.segments, 3u);
  // A frame that fails to load: an error, and neither the file nor a spill.
  WriteBytes(frames + "/frame_0009.obj", "v 1 2\n");
  const std::string failed = out_dir + "/failed.amrg";
  EXPECT_FALSE(EncodeToFile(frames, failed, options).ok());
  EXPECT_EQ(test::ListNames(out_dir), std::vector<std::string>{"seq.amrg"});
}

TEST(SequenceFile, DecodeFramesWritesWhatAWholeDecodeWrites) {
  if (!test::ToolsBuilt()) GTEST_SKIP() << "tools not built";
  TempDir dir;
  const std::string path = dir.File("seq.amrg");
  WriteBytes(path, EncodeFigure(dir, 3));
  ASSERT_EQ(RunCli("amrg-decode", "-q -o " + Quote(dir.File("whole")) + " " + Quote(path), dir.path()).exit_code, 0);
  ASSERT_EQ(RunCli("amrg-decode", "-q -o " + Quote(dir.File("part")) + " --frames 11:13 " + Quote(path),
                   dir.path()).exit_code, 0);
  for (const char* name : {"frame_0011.obj", "frame_0012.obj", "frame_0013.obj", "material.mtl"}) {
    const std::string part = ReadBytes(dir.File("part") + "/" + name);
    EXPECT_FALSE(part.empty()) << name;
    EXPECT_EQ(part, ReadBytes(dir.File("whole") + "/" + name)) << name;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.File("part") + "/frame_0010.obj"));
}

}  // namespace
}  // namespace amrg

// The .amrg container: round trip, determinism, framing, hostile input.
#include <gtest/gtest.h>
#include <zlib.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include "amrg/container.h"
#include "amrg/version.h"
#include "codec_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

using testing::MakeTestSequence;

std::string Write(const EncodedSequence& s) {
  auto bytes = WriteContainer(s);
  EXPECT_TRUE(bytes.ok()) << bytes.status().message();
  return bytes.ok() ? *bytes : std::string();
}

const std::string& SmallFile() {
  static const std::string bytes = Write(MakeTestSequence());
  return bytes;
}

uint32_t ReadU32(const std::string& b, size_t pos) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<uint8_t>(b[pos + i])) << (8 * i);
  return v;
}

void PutU32(std::string* b, size_t pos, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*b)[pos + i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

std::string Chunk(const std::string& type, const std::string& payload) {
  std::string out = type;
  out.resize(8);
  PutU32(&out, 4, static_cast<uint32_t>(payload.size()));
  out += payload;
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(type.data()), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()), static_cast<uInt>(payload.size()));
  out.resize(out.size() + 4);
  PutU32(&out, out.size() - 4, static_cast<uint32_t>(crc));
  return out;
}

// Recomputes the CRC of the chunk at `offset` (after a deliberate edit).
void FixCrc(std::string* b, size_t offset) {
  const uint32_t length = ReadU32(*b, offset + 4);
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(b->data() + offset), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(b->data() + offset + 8), length);
  PutU32(b, offset + 8 + length, static_cast<uint32_t>(crc));
}

const ChunkInfo* FindChunk(const std::vector<ChunkInfo>& chunks, const std::string& type, int nth = 0) {
  for (const ChunkInfo& c : chunks) {
    if (c.type == type && nth-- == 0) return &c;
  }
  return nullptr;
}

bool OneLine(const std::string& s) { return !s.empty() && s.find('\n') == std::string::npos; }

// One set of corrections per segment: CORR (1.2) or CORA (1.5), not both;
// each kept as it was read, so a file rewritten keeps its chunk.
TEST(Container, ASegmentHasOneCorrectionsChunkAndKeepsItsCoding) {
  EncodedSequence seq = MakeTestSequence();
  EncodedSegment& g = seq.segments[0];
  VertexCorrections k;
  k.vertex_count = static_cast<uint32_t>(g.base_mesh.mesh.positions.size());
  k.frame_count = g.frame_count;
  k.steps.assign(k.frame_count, {1e-3, 2e-3});
  k.modes.assign(k.frame_count, 0);
  k.values.assign(size_t{k.vertex_count} * k.frame_count, {0, 0, 0});
  k.values[1] = {1, -2, 3};
  for (CorrectionCoding coding : {CorrectionCoding::kPerFrame, CorrectionCoding::kAdaptive}) {
    k.coding = coding;
    g.corrections = k;
    const std::string bytes = Write(seq);
    auto chunks = ListChunks(bytes);
    ASSERT_TRUE(chunks.ok());
    const std::string own = coding == CorrectionCoding::kAdaptive ? "CORA" : "CORR";
    const std::string other = coding == CorrectionCoding::kAdaptive ? "CORR" : "CORA";
    const ChunkInfo* c = FindChunk(*chunks, own);
    ASSERT_NE(c, nullptr) << own;
    EXPECT_EQ(FindChunk(*chunks, other), nullptr);
    auto back = ReadContainer(bytes);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ASSERT_TRUE(back->segments[0].corrections.has_value());
    EXPECT_EQ(back->segments[0].corrections->coding, coding);
    EXPECT_TRUE(Equal(seq, *back));
    // The same payload again under the other type, right after it.
    std::string twice = bytes;
    const std::string payload = bytes.substr(c->offset + 8, c->length);
    twice.insert(c->offset + 12 + c->length, Chunk(other, payload));
    auto refused = ReadContainer(twice);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.status().message().find("a second corrections chunk"), std::string::npos)
        << refused.status().message();
  }
}

TEST(Container, RoundTripPreservesEveryFieldBitExactly) {
  const EncodedSequence original = MakeTestSequence();
  auto read = ReadContainer(SmallFile());
  ASSERT_TRUE(read.ok()) << read.status().message();
  std::string diff;
  EXPECT_TRUE(Equal(original, *read, &diff)) << "first difference: " << diff;
  // Spot checks that Equal really looks at the fields.
  EXPECT_EQ(read->frame_names[4], "frame_0004.obj");
  EXPECT_EQ(read->segments[1].extra_chunks[0].type, "xRES");
  EXPECT_EQ(read->segments[0].tracks.status[read->segments[0].tracks.index(2, 2)], TrackStatus::kPredicted);
  EncodedSequence changed = *read;
  changed.segments[1].tracks.positions[3].y() += 1e-12;
  EXPECT_FALSE(Equal(original, changed, &diff));
  EXPECT_EQ(diff, "segments[1].tracks.positions[3]");
}

TEST(Container, VerifyOptionAcceptsCanonicalInput) {
  ContainerOptions options;
  options.verify = true;
  auto bytes = WriteContainer(MakeTestSequence(), options);
  ASSERT_TRUE(bytes.ok()) << bytes.status().message();
  EXPECT_EQ(*bytes, SmallFile());
}

TEST(Container, VerifyOptionNamesNonCanonicalTracks) {
  EncodedSequence s = MakeTestSequence();
  s.segments[0].tracks.positions[0].x() += 0.3 * s.segments[0].tracks.step;  // off the grid
  ContainerOptions options;
  options.verify = true;
  auto bytes = WriteContainer(s, options);
  ASSERT_FALSE(bytes.ok());
  EXPECT_NE(bytes.status().message().find("segments[0].tracks.positions[0]"), std::string::npos)
      << bytes.status().message();
}

TEST(Container, EncodingIsDeterministic) {
  // Rebuilding the sequence from scratch (Draco, quantisation) and writing it
  // again gives the same bytes.
  EXPECT_EQ(Write(MakeTestSequence()), SmallFile());
}

TEST(Container, RewritingADecodedFileReproducesItsBytes) {
  auto read = ReadContainer(SmallFile());
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_EQ(Write(*read), SmallFile());
}

TEST(Container, EmptySequenceRoundTrips) {
  EncodedSequence s;
  const std::string bytes = Write(s);
  auto read = ReadContainer(bytes);
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_TRUE(Equal(s, *read));
  EXPECT_EQ(bytes.size(), 12u + (12u + 13u) + 12u);  // header, HEAD, END
}

TEST(Container, TruncationAtEveryLengthFailsCleanly) {
  const std::string& bytes = SmallFile();
  ASSERT_GT(bytes.size(), 500u);
  for (size_t len = 0; len < bytes.size(); ++len) {
    const std::string_view prefix(bytes.data(), len);
    auto read = ReadContainer(prefix);
    ASSERT_FALSE(read.ok()) << "length " << len;
    EXPECT_EQ(read.status().code(), StatusCode::kInvalidData) << len;
    EXPECT_TRUE(OneLine(read.status().message())) << read.status().message();
    EXPECT_NE(read.status().message().find("truncated"), std::string::npos)
        << "length " << len << ": " << read.status().message();
    EXPECT_FALSE(ListChunks(prefix).ok()) << len;
  }
}

TEST(Container, RandomBitFlipsAreDetectedOrHarmless) {
  const std::string& bytes = SmallFile();
  const EncodedSequence original = MakeTestSequence();
  std::mt19937_64 rng(20240601);
  int errors = 0, identical = 0;
  for (int i = 0; i < 1000; ++i) {
    std::string damaged = bytes;
    const size_t bit = rng() % (damaged.size() * 8);
    damaged[bit / 8] = static_cast<char>(damaged[bit / 8] ^ (1 << (bit % 8)));
    auto read = ReadContainer(damaged);
    if (!read.ok()) {
      ++errors;
      EXPECT_TRUE(OneLine(read.status().message())) << read.status().message();
    } else {
      // Only a flip the format ignores may pass (the minor version byte).
      EXPECT_TRUE(Equal(original, *read)) << "bit " << bit << " changed the decode silently";
      ++identical;
    }
  }
  EXPECT_GT(errors, 990);
  std::cout << "[ bit flips ] " << errors << " errors, " << identical << " identical decodes\n";
}

// Corruption that the CRC does not catch (a forged CRC): the part decoders
// must still fail cleanly or decode something, never crash or hang.
TEST(Container, CorruptPayloadsWithValidCrcNeverCrash) {
  const std::string& bytes = SmallFile();
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  std::mt19937_64 rng(77);
  int errors = 0, accepted = 0;
  for (int i = 0; i < 3000; ++i) {
    const ChunkInfo& c = (*chunks)[rng() % chunks->size()];
    if (c.length == 0) continue;
    std::string damaged = bytes;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const size_t pos = c.offset + 8 + rng() % c.length;
      if (rng() % 2) {
        damaged[pos] = static_cast<char>(damaged[pos] ^ (1 << (rng() % 8)));
      } else {
        damaged[pos] = static_cast<char>(rng());
      }
    }
    FixCrc(&damaged, c.offset);
    auto read = ReadContainer(damaged);
    if (read.ok()) {
      ++accepted;
    } else {
      ++errors;
      const std::string& m = read.status().message();
      EXPECT_TRUE(OneLine(m)) << m;
      EXPECT_NE(m.find("chunk "), std::string::npos) << m;
    }
  }
  std::cout << "[ forged CRC ] " << errors << " errors, " << accepted << " accepted\n";
  EXPECT_GT(errors, 0);
}

TEST(Container, UnknownChunksAreSkippedAndKept) {
  const std::string& bytes = SmallFile();
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* texr = FindChunk(*chunks, "TEXR");
  const ChunkInfo* trck = FindChunk(*chunks, "TRCK", 0);
  ASSERT_TRUE(texr && trck);
  // Insert one unknown chunk after TEXR (sequence scope) and one after the
  // first TRCK (segment 0 scope); later offsets shift, nothing else changes.
  const size_t after_trck = trck->offset + 12 + trck->length;
  const size_t after_texr = texr->offset + 12 + texr->length;
  std::string edited = bytes;
  edited.insert(after_trck, Chunk("fUTR", "a future per-frame correction"));
  edited.insert(after_texr, Chunk("nEWS", std::string(100, '\x7f')));
  // The frame index still names the old offsets: refused until it is dropped.
  EXPECT_FALSE(ReadContainer(edited).ok());
  auto read = ReadContainer(test::WithoutFrameIndex(edited));
  ASSERT_TRUE(read.ok()) << read.status().message();
  EncodedSequence expected = MakeTestSequence();
  expected.extra_chunks.insert(expected.extra_chunks.begin(), ExtraChunk{"nEWS", std::string(100, '\x7f')});
  expected.segments[0].extra_chunks.insert(expected.segments[0].extra_chunks.begin(),
                                           ExtraChunk{"fUTR", "a future per-frame correction"});
  std::string diff;
  EXPECT_TRUE(Equal(expected, *read, &diff)) << diff;
}

TEST(Container, UnknownMajorVersionIsRejectedWithItsOwnError) {
  std::string bytes = SmallFile();
  bytes[8] = static_cast<char>(kFormatMajor + 1);
  bytes[9] = 0;
  auto read = ReadContainer(bytes);
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kUnsupported);
  EXPECT_NE(read.status().message().find("unsupported .amrg format version 2.0"), std::string::npos)
      << read.status().message();
  auto header = ReadContainerHeader(bytes);
  EXPECT_EQ(header.status().code(), StatusCode::kUnsupported);
}

TEST(Container, NewerMinorVersionIsRead) {
  std::string bytes = SmallFile();
  bytes[9] = static_cast<char>(kFormatMinor + 3);
  auto read = ReadContainer(bytes);
  ASSERT_TRUE(read.ok()) << read.status().message();
  auto header = ReadContainerHeader(bytes);
  ASSERT_TRUE(header.ok());
  EXPECT_EQ(header->format_minor, kFormatMinor + 3);
}

TEST(Container, BadMagicIsRejected) {
  auto read = ReadContainer("not an amrg file at all");
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("bad magic"), std::string::npos);
}

TEST(Container, TrailingBytesAfterEndAreRejected) {
  auto read = ReadContainer(SmallFile() + "x");
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("1 trailing byte(s) after the END chunk"), std::string::npos)
      << read.status().message();
}

TEST(Container, CrcErrorNamesChunkTypeIndexAndOffset) {
  std::string bytes = SmallFile();
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* trck = FindChunk(*chunks, "TRCK", 1);
  ASSERT_NE(trck, nullptr);
  const size_t index = static_cast<size_t>(trck - chunks->data());
  bytes[trck->offset + 8 + trck->length / 2] ^= 0x10;
  auto read = ReadContainer(bytes);
  ASSERT_FALSE(read.ok());
  const std::string expected = "chunk TRCK #" + std::to_string(index) + " at offset " + std::to_string(trck->offset) +
                               ": CRC mismatch";
  EXPECT_EQ(read.status().message().substr(0, expected.size()), expected) << read.status().message();
  auto listed = ListChunks(bytes);
  ASSERT_TRUE(listed.ok());
  EXPECT_FALSE((*listed)[index].crc_ok);
}

TEST(Container, ListChunksShowsTheLayout) {
  auto chunks = ListChunks(SmallFile());
  ASSERT_TRUE(chunks.ok()) << chunks.status().message();
  std::string types;
  for (const ChunkInfo& c : *chunks) {
    types += c.type + (c.segment >= 0 ? std::to_string(c.segment) : "") + "|";
    EXPECT_TRUE(c.crc_ok);
  }
  EXPECT_EQ(types,
            "HEAD|TEXR|xMET|SEGM0|BMSH0|GRPH0|SKIN0|TRCK0|xRES0|SEGM1|BMSH1|GRPH1|SKIN1|TRCK1|xRES1|FIDX|END |");
  EXPECT_EQ((*chunks)[0].offset, 12u);
  for (size_t i = 1; i < chunks->size(); ++i) {
    EXPECT_EQ((*chunks)[i].offset, (*chunks)[i - 1].offset + 12 + (*chunks)[i - 1].length);
  }
  EXPECT_FALSE(FindChunk(*chunks, "xRES")->known);
  EXPECT_TRUE(FindChunk(*chunks, "TRCK")->known);
}

TEST(Container, ReaderRejectsFrameNamesThatEscapeTheOutputDirectory) {
  EncodedSequence s = MakeTestSequence();
  s.frame_names[2] = "x.x";  // replaced by "../" below, same length
  std::string bytes = Write(s);
  const size_t pos = bytes.find("x.x");
  ASSERT_NE(pos, std::string::npos);
  bytes.replace(pos, 3, "../");
  FixCrc(&bytes, 12);  // HEAD is the first chunk
  auto read = ReadContainer(bytes);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("chunk HEAD #0 at offset 12: frame name 2 is not a valid file name"),
            std::string::npos)
      << read.status().message();
}

TEST(Container, SegmentWithoutTracksIsRejected) {
  std::string bytes = SmallFile();
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* trck = FindChunk(*chunks, "TRCK", 0);
  bytes.erase(trck->offset, 12 + trck->length);
  auto read = ReadContainer(bytes);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("SEGM #3 at offset"), std::string::npos) << read.status().message();
  EXPECT_NE(read.status().message().find("segment has no TRCK chunk"), std::string::npos);
}

TEST(Container, MissingSegmentIsRejected) {
  std::string bytes = SmallFile();
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* segm1 = FindChunk(*chunks, "SEGM", 1);
  const ChunkInfo* end = FindChunk(*chunks, "END ");
  bytes.erase(segm1->offset, end->offset - segm1->offset);
  auto read = ReadContainer(bytes);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("file ends after 1 of 2 segments, 3 of 5 frames"), std::string::npos)
      << read.status().message();
}

TEST(Container, WriterRejectsWhatTheReaderWouldReject) {
  {
    EncodedSequence s = MakeTestSequence();
    s.segments[1].first_frame = 2;
    EXPECT_FALSE(WriteContainer(s).ok());
  }
  {
    EncodedSequence s = MakeTestSequence();
    s.frame_names[0] = "dir/frame.obj";
    auto w = WriteContainer(s);
    ASSERT_FALSE(w.ok());
    EXPECT_NE(w.status().message().find("frame_names[0]"), std::string::npos);
  }
  {
    EncodedSequence s = MakeTestSequence();
    s.extra_chunks[0].type = "TRCK";
    EXPECT_FALSE(WriteContainer(s).ok());
  }
  {
    EncodedSequence s = MakeTestSequence();
    s.segments[0].base_mesh.bytes.clear();
    auto w = WriteContainer(s);
    ASSERT_FALSE(w.ok());
    EXPECT_NE(w.status().message().find("EncodeBaseMeshCanonical"), std::string::npos);
  }
  {
    EncodedSequence s = MakeTestSequence();
    s.segments[0].binding.vertices[3][0].weight -= 1;
    auto w = WriteContainer(s);
    ASSERT_FALSE(w.ok());
    EXPECT_NE(w.status().message().find("segments[0].skin: vertex 3"), std::string::npos) << w.status().message();
  }
  {
    EncodedSequence s = MakeTestSequence();
    s.segments[0].binding.vertices.pop_back();
    EXPECT_FALSE(WriteContainer(s).ok());
  }
  {
    EncodedSequence s = MakeTestSequence();
    s.segments[1].tracks.frame_count = 3;
    EXPECT_FALSE(WriteContainer(s).ok());
  }
}

// A segment without a SKIN chunk is bound at decode from vertex_node; with no
// vertex that has a node nothing can decode it. The writer refuses it, and
// the reader reports it at read time (not later, at BindSegments).
TEST(Container, SegmentThatNoDecoderCouldBindIsRefused) {
  EncodedSequence s = MakeTestSequence();
  s.segments[0].binding.vertices.clear();
  std::fill(s.segments[0].graph.vertex_node.begin(), s.segments[0].graph.vertex_node.end(), kInvalidIndex);
  auto w = WriteContainer(s);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.status().message().find("segments[0] stores no binding and no vertex with a node"), std::string::npos)
      << w.status().message();
  s.segments[0].graph.vertex_node.clear();
  EXPECT_FALSE(WriteContainer(s).ok());

  // The same segment forged into a valid file: drop its SKIN, replace its GRPH.
  std::string bytes = Write(MakeTestSequence());
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* skin = FindChunk(*chunks, "SKIN", 0);
  const ChunkInfo* grph = FindChunk(*chunks, "GRPH", 0);
  ASSERT_TRUE(skin && grph);
  ASSERT_LT(grph->offset, skin->offset);
  auto payload = EncodeGraph(s.segments[0].graph);
  ASSERT_TRUE(payload.ok());
  bytes.erase(skin->offset, 12 + skin->length);
  bytes.replace(grph->offset, 12 + grph->length, Chunk("GRPH", *payload));
  auto read = ReadContainer(bytes);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("GRPH"), std::string::npos) << read.status().message();
  EXPECT_NE(read.status().message().find("no SKIN chunk and no vertex with a node"), std::string::npos)
      << read.status().message();
}

// Golden file: the bytes of MakeTestSequence() at this format version. A
// change of the encoding fails here until the golden file is regenerated on
// purpose (AMRG_UPDATE_GOLDEN=1) and the format version bumped if needed.
TEST(Container, GoldenFileDecodesAndMatchesTheEncoder) {
  const std::string path = std::string(AMRG_SOURCE_DIR) + "/tests/golden/v" + std::to_string(kFormatMajor) + "." +
                           std::to_string(kFormatMinor) + "/container_small.amrg";
  if (std::getenv("AMRG_UPDATE_GOLDEN")) {
    std::ofstream(path, std::ios::binary) << SmallFile();
    GTEST_SKIP() << "golden file rewritten: " << path;
  }
  std::ifstream in(path, std::ios::binary);
  ASSERT_TRUE(in) << "missing golden file " << path << " (run with AMRG_UPDATE_GOLDEN=1 to create it)";
  std::stringstream golden;
  golden << in.rdbuf();
  auto read = ReadContainer(golden.str());
  ASSERT_TRUE(read.ok()) << read.status().message();
  std::string diff;
  EXPECT_TRUE(Equal(MakeTestSequence(), *read, &diff)) << diff;
  EXPECT_TRUE(golden.str() == SmallFile())
      << "the encoder's output changed: if intended, rerun with AMRG_UPDATE_GOLDEN=1 (and bump the format version "
         "if old files no longer decode the same)";
}

}  // namespace
}  // namespace amrg

namespace amrg {
namespace {

// amrg-info: listing of a valid file (exit 0), one error line and exit 2 on a
// truncated one. Skipped when the tools are not built.
TEST(AmrgInfo, ListsAValidFileAndRejectsATruncatedOne) {
  const std::string tool = std::string(AMRG_TOOLS_DIR) + "/amrg-info";
  if (!std::ifstream(tool)) GTEST_SKIP() << "amrg-info not built";
  const std::string dir = ::testing::TempDir();
  const std::string good = dir + "/amrg_info_good.amrg", bad = dir + "/amrg_info_bad.amrg";
  std::ofstream(good, std::ios::binary) << SmallFile();
  std::ofstream(bad, std::ios::binary) << SmallFile().substr(0, 1000);
  const std::string out = dir + "/amrg_info.out", err = dir + "/amrg_info.err";
  auto run = [&](const std::string& args) {
    const int rc = std::system((tool + " " + args + " > " + out + " 2> " + err).c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  auto slurp = [](const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  ASSERT_EQ(run(good), 0) << slurp(err);
  EXPECT_NE(slurp(out).find("chunks: 17"), std::string::npos) << slurp(out);
  EXPECT_NE(slurp(out).find("frame index: yes"), std::string::npos) << slurp(out);
  EXPECT_NE(slurp(out).find("segment 1: frames 3..4"), std::string::npos) << slurp(out);
  ASSERT_EQ(run(good + " --json"), 0);
  EXPECT_NE(slurp(out).find("\"crc_ok\": true"), std::string::npos);
  EXPECT_EQ(run(bad), 2);
  const std::string e = slurp(err);
  EXPECT_EQ(e.rfind("error: truncated: chunk TRCK #7", 0), 0u) << e;
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
}

}  // namespace
}  // namespace amrg

// Golden .amrg of a generated sequence, per format version (kept forever):
// the encoder must reproduce its bytes, and decoding it must give the frames
// whose checksum is stored beside it. A format or encoder change fails here
// until the golden files are regenerated on purpose (AMRG_UPDATE_GOLDEN=1)
// and, for a format change, the format version in version.h is bumped.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "amrg/codec.h"
#include "amrg/io.h"
#include "amrg/synth.h"
#include "amrg/version.h"
#include "synth_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

std::string GoldenPath(const std::string& name, int minor = kFormatMinor) {
  return std::string(AMRG_SOURCE_DIR) + "/tests/golden/v" + std::to_string(kFormatMajor) + "." +
         std::to_string(minor) + "/" + name;
}

// 64-bit FNV-1a over the decoded positions (bit patterns) of every frame,
// both reconstructions.
uint64_t DecodedChecksum(EncodedSequence& seq) {
  uint64_t h = 1469598103934665603ull;
  auto mix = [&](const void* data, size_t n) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  EXPECT_TRUE(BindSegments(seq).ok());
  for (ReconstructMethod method : {ReconstructMethod::kSkin, ReconstructMethod::kPaper})
    for (uint32_t t = 0; t < seq.frame_count; ++t) {
      auto frame = DecodeFrame(seq, t, method);
      EXPECT_TRUE(frame.ok()) << frame.status().ToString();
      if (!frame.ok()) return 0;
      for (const Vec3& p : frame->positions) mix(p.data(), 3 * sizeof(double));
    }
  return h;
}

// The golden figure: untextured, one material (what every version up to
// 1.1 encoded), or with `materials` > 1 materials, each its own 16-pixel
// texture (1.2).
std::string EncodeGoldenSequence(int materials = 1) {
  test::TempDir dir;
  SynthOptions options;
  options.frames = 4;
  options.triangles = 2500;
  options.seed = 7;
  options.materials = materials;
  options.texture = materials > 1;
  options.texture_size = 16;
  auto gen = FigureGenerator::Create(options);
  EXPECT_TRUE(gen.ok()) << gen.status().ToString();
  WriteOptions wo;
  EXPECT_TRUE(WriteFigureMaterials(*gen, dir.path(), &wo).ok());
  for (int t = 0; t < options.frames; ++t) {
    auto frame = gen->MakeFrame(t);
    EXPECT_TRUE(frame.ok()) << frame.status().ToString();
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%04d.obj", t);
    EXPECT_TRUE(WriteFrame(frame->frame, dir.path() + name, wo).ok());
  }
  auto bytes = EncodeToBytes(dir.path(), EncoderOptions{});
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// `bytes` must be the golden file `name`.amrg of this version, and decoding
// it must give `name`.checksum; AMRG_UPDATE_GOLDEN=1 writes both instead.
void ExpectGolden(const std::string& name, const std::string& bytes) {
  const std::string amrg = GoldenPath(name + ".amrg"), sum = GoldenPath(name + ".checksum");
  ASSERT_FALSE(bytes.empty());
  if (std::getenv("AMRG_UPDATE_GOLDEN")) {
    auto seq = ReadContainer(bytes);
    ASSERT_TRUE(seq.ok());
    std::ofstream(amrg, std::ios::binary) << bytes;
    std::ofstream(sum) << std::hex << DecodedChecksum(*seq) << "\n";
    GTEST_SKIP() << "golden files rewritten: " << amrg;
  }
  const std::string golden = ReadAll(amrg);
  ASSERT_FALSE(golden.empty()) << "missing " << amrg << " (AMRG_UPDATE_GOLDEN=1 creates it)";
  EXPECT_TRUE(bytes == golden) << "the encoder's output changed (" << bytes.size() << " vs " << golden.size()
                               << " bytes): regenerate with AMRG_UPDATE_GOLDEN=1 on purpose, and bump the "
                                  "format version if the format changed";
  auto seq = ReadContainer(golden);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  std::ostringstream actual;
  actual << std::hex << DecodedChecksum(*seq) << "\n";
  EXPECT_EQ(actual.str(), ReadAll(sum)) << "decoding the golden file changed";
}

// The golden figure of this version has 3 materials (1.2: MATL, TEXA, FMAT).
TEST(FormatGolden, EncoderReproducesTheGoldenFileAndDecodeMatchesItsChecksum) {
  ExpectGolden("figure_4f", EncodeGoldenSequence(/*materials=*/3));
}

// The remeshed golden figure (1.6; 1.7 welds its copies, CORW; 1.8 patches
// the frames that miss, PTCH): 4 frames tessellated anew each, 20k
// triangles, at a bound where one tracked segment holds them with local
// patches (before 1.8: with its corrections on the subdivided base mesh).
// Since 1.9 also 6 frames of 8k triangles at 0.5, whose patches remove
// regions (PTCA; the 4-frame figure's remove a few triangles each, which
// PTCH still codes in fewer bytes).
std::string EncodeRemeshedGoldenSequence(int frames = 4, uint32_t triangles = 20000, double bound = 0.2) {
  test::TempDir dir;
  auto seq = test::WriteRemeshedFigure(frames, triangles, dir.path());
  EXPECT_TRUE(seq.ok()) << seq.status().ToString();
  if (!seq.ok()) return {};
  EncoderOptions encoder;
  encoder.max_error_pct = bound;  // 0.3 needs no patch at 20k since the measure is proven (2026-12-22)
  auto bytes = EncodeToBytes(dir.path(), encoder);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

TEST(FormatGolden, RemeshedGoldenFileHasWeldedCorrectionsAndPatchesAndDecodesToItsChecksum) {
  const std::string bytes = EncodeRemeshedGoldenSequence();
  ExpectGolden("figure_remeshed_4f", bytes);
  EXPECT_GT(test::CountChunks(bytes, "CORW"), 0u) << "the remeshed golden figure holds no CORW chunk: 1.7 is not covered";
  EXPECT_GT(test::CountChunks(bytes, "PTCH"), 0u) << "the remeshed golden figure holds no PTCH chunk: 1.8 is not covered";
  const std::string regions = EncodeRemeshedGoldenSequence(6, 8000, 0.5);
  ExpectGolden("figure_remeshed_6f", regions);
  EXPECT_GT(test::CountChunks(regions, "PTCA"), 0u) << "the 6-frame remeshed golden figure holds no PTCA chunk: 1.9 is not covered";
}

// A sequence of one material (here none) has none of the material chunks.
TEST(FormatGolden, OneMaterialFigureHasNoMaterialChunks) {
  const std::string bytes = EncodeGoldenSequence();
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok()) << chunks.status().ToString();
  for (const ChunkInfo& c : *chunks) EXPECT_TRUE(c.type != "MATL" && c.type != "TEXA" && c.type != "FMAT") << c.type;
}

// Every older minor of this major stays readable and decodes exactly as it
// did (its checksum was written by the encoder of its own version).
TEST(FormatGolden, OlderVersionsStillDecodeToTheirChecksums) {
  for (int minor = 0; minor < kFormatMinor; ++minor) {
    const std::string dir = std::string(AMRG_SOURCE_DIR) + "/tests/golden/v" + std::to_string(kFormatMajor) + "." +
                            std::to_string(minor) + "/";
    const std::string golden = ReadAll(dir + "figure_4f.amrg");
    ASSERT_FALSE(golden.empty()) << "missing " << dir << "figure_4f.amrg";
    auto seq = ReadContainer(golden);
    ASSERT_TRUE(seq.ok()) << dir << ": " << seq.status().ToString();
    std::ostringstream actual;
    actual << std::hex << DecodedChecksum(*seq) << "\n";
    EXPECT_EQ(actual.str(), ReadAll(dir + "figure_4f.checksum")) << dir << ": decoding changed";
    auto small = ReadContainer(ReadAll(dir + "container_small.amrg"));
    EXPECT_TRUE(small.ok()) << dir << "container_small.amrg: " << small.status().ToString();
    // Since 1.6: a remeshed figure with corrections (CORS in 1.6).
    const std::string remeshed = ReadAll(dir + "figure_remeshed_4f.amrg");
    if (remeshed.empty()) continue;
    auto r = ReadContainer(remeshed);
    ASSERT_TRUE(r.ok()) << dir << "figure_remeshed_4f.amrg: " << r.status().ToString();
    std::ostringstream remeshed_sum;
    remeshed_sum << std::hex << DecodedChecksum(*r) << "\n";
    EXPECT_EQ(remeshed_sum.str(), ReadAll(dir + "figure_remeshed_4f.checksum")) << dir << ": decoding changed";
  }
}

}  // namespace
}  // namespace amrg

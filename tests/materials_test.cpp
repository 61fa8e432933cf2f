// Several materials (issue 10): the OBJ/MTL reader keeps every material and
// each face's, warns about what it does not carry; FMAT codes the per-face
// ids; MATL/TEXA/FMAT go through the container (a file of one material stays
// a 1.1 file); the encoder keeps each face's material through consistent and
// remeshed segments, the decoder writes them back (OBJ + MTL + textures) and
// the glTF export has one primitive per material.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <random>
#include <set>

#include "amrg/codec.h"
#include "amrg/gltf.h"
#include "amrg/io.h"
#include "amrg/materials.h"
#include "amrg/synth.h"
#include "amrg/version.h"
#include "codec_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::ReadBytes;
using test::TempDir;
using test::WriteBytes;

// Three usemtl groups (body, face, hair; body again at the end), one face
// before the first usemtl.
const char* kThreeMaterialObj =
    "mtllib character.mtl\n"
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    "f 1/1 2/2 3/3\n"
    "usemtl face\n"
    "f 1/1 3/3 4/4\n"
    "usemtl hair\n"
    "f 2/1 5/2 6/3\n"
    "f 2/1 6/3 3/4\n"
    "usemtl body\n"
    "f 4/1 3/2 6/3\n";

const char* kThreeMaterialMtl =
    "newmtl body\n"
    "Kd 0.8 0.8 0.8\n"
    "Ks 0.5 0.5 0.5\n"
    "Ns 20\n"
    "map_Kd body.png\n"
    "newmtl face\n"
    "d 1\n"
    "illum 2\n"
    "map_Kd face.png\n"
    "map_Bump face_normal.png\n"
    "newmtl hair\n"
    "map_Kd hair.png\n"
    "newmtl unused\n"
    "map_Kd unused.png\n";

bool HasWarning(const std::vector<std::string>& warnings, const std::string& part) {
  return std::any_of(warnings.begin(), warnings.end(), [&](const std::string& w) { return w.find(part) != std::string::npos; });
}

TEST(ReadMaterials, EveryMaterialAndEachFacesMaterialAreKept) {
  TempDir dir;
  WriteBytes(dir.File("c.obj"), kThreeMaterialObj);
  WriteBytes(dir.File("character.mtl"), kThreeMaterialMtl);
  for (const char* png : {"body.png", "face.png", "hair.png"}) WriteBytes(dir.File(png), png);
  ReadReport rep;
  auto f = ReadFrame(dir.File("c.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  // The face before any usemtl takes the MTL's first material (body).
  ASSERT_EQ(f->materials.size(), 3u);
  EXPECT_EQ(f->materials[0], (Material{"body", dir.File("body.png")}));
  EXPECT_EQ(f->materials[1], (Material{"face", dir.File("face.png")}));
  EXPECT_EQ(f->materials[2], (Material{"hair", dir.File("hair.png")}));
  EXPECT_EQ(f->triangle_materials, (std::vector<uint32_t>{0, 1, 2, 2, 0}));
  EXPECT_EQ(f->material_name, "body");
  EXPECT_EQ(f->texture_path, dir.File("body.png"));
  // What is not carried is named, never dropped in silence.
  // (d 1 is what the decoder writes back: nothing lost.)
  EXPECT_TRUE(HasWarning(rep.warnings, "Kd, Ks, Ns, illum, map_Bump")) << ::testing::PrintToString(rep.warnings);
  EXPECT_TRUE(HasWarning(rep.warnings, "'unused'")) << ::testing::PrintToString(rep.warnings);
}

TEST(ReadMaterials, OneMaterialFileHasNoPerFaceIds) {
  TempDir dir;
  WriteBytes(dir.File("c.obj"), "mtllib m.mtl\nusemtl skin\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  WriteBytes(dir.File("m.mtl"), "newmtl skin\nmap_Kd skin.png\n");
  ReadReport rep;
  auto f = ReadFrame(dir.File("c.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->materials.size(), 1u);
  EXPECT_TRUE(f->triangle_materials.empty());
  EXPECT_EQ(f->material_name, "skin");
  EXPECT_TRUE(HasWarning(rep.warnings, "skin.png not found"));
}

TEST(ReadMaterials, PlyHasNoMaterials) {
  TempDir dir;
  Frame tri;
  tri.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  tri.triangles = {{0, 1, 2}};
  WriteOptions wo;
  wo.format = MeshFormat::kPly;
  ASSERT_TRUE(WriteFrame(tri, dir.File("t.ply"), wo).ok());
  auto f = ReadFrame(dir.File("t.ply"));
  ASSERT_TRUE(f.ok());
  EXPECT_TRUE(f->materials.empty());
  EXPECT_TRUE(f->triangle_materials.empty());
}

TEST(WriteMaterials, ObjAndMtlReadBackWithTheSameMaterials) {
  TempDir dir;
  WriteBytes(dir.File("c.obj"), kThreeMaterialObj);
  WriteBytes(dir.File("character.mtl"), kThreeMaterialMtl);
  auto f = ReadFrame(dir.File("c.obj"));
  ASSERT_TRUE(f.ok());
  TempDir out;
  std::vector<Material> mtl = f->materials;
  for (Material& m : mtl) m.texture_path = std::filesystem::path(m.texture_path).filename().string();
  ASSERT_TRUE(WriteMtl(out.File("material.mtl"), mtl).ok());
  WriteOptions wo;
  wo.mtl_file_name = "material.mtl";
  ASSERT_TRUE(WriteFrame(*f, out.File("c.obj"), wo).ok());
  ReadReport rep;
  auto g = ReadFrame(out.File("c.obj"), &rep);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->triangles, f->triangles);
  EXPECT_EQ(g->triangle_materials, f->triangle_materials);
  ASSERT_EQ(g->materials.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(g->materials[i].name, f->materials[i].name);
    EXPECT_EQ(g->materials[i].texture_path, out.File(mtl[i].texture_path));
  }
  // One usemtl per run of equal materials.
  const std::string text = ReadBytes(out.File("c.obj"));
  size_t groups = 0;
  for (size_t p = 0; (p = text.find("usemtl ", p)) != std::string::npos; ++p) ++groups;
  EXPECT_EQ(groups, 4u);
}

// ---- FMAT ----

TEST(FaceMaterials, RoundTripAndRunsAreCheap) {
  std::vector<uint32_t> ids;
  for (uint32_t m = 0; m < 3; ++m) ids.insert(ids.end(), 3000, m);
  auto bytes = EncodeFaceMaterials(ids, 3);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_LT(bytes->size(), 40u) << "9000 triangles in 3 runs";
  auto back = DecodeFaceMaterials(*bytes, ids.size(), 3);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, ids);
  std::vector<uint32_t> scattered(5000);
  for (size_t f = 0; f < scattered.size(); ++f) scattered[f] = static_cast<uint32_t>((f * 7919) % 5);
  auto s = EncodeFaceMaterials(scattered, 5);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(*DecodeFaceMaterials(*s, scattered.size(), 5), scattered);
}

TEST(FaceMaterials, DamagedOrTruncatedPayloadsAreRejected) {
  std::vector<uint32_t> ids(200);
  for (size_t f = 0; f < ids.size(); ++f) ids[f] = static_cast<uint32_t>(f / 37 % 4);
  const std::string bytes = *EncodeFaceMaterials(ids, 4);
  EXPECT_FALSE(DecodeFaceMaterials(bytes, ids.size() + 1, 4).ok()) << "triangle count of another mesh";
  EXPECT_FALSE(DecodeFaceMaterials(bytes, ids.size(), 3).ok()) << "an id >= the material count";
  EXPECT_FALSE(DecodeFaceMaterials(bytes, ids.size(), 1).ok());
  for (size_t n = 0; n < bytes.size(); ++n)
    EXPECT_FALSE(DecodeFaceMaterials(bytes.substr(0, n), ids.size(), 4).ok()) << "truncated at " << n;
  EXPECT_FALSE(DecodeFaceMaterials(bytes + '\0', ids.size(), 4).ok()) << "a trailing byte";
  EXPECT_FALSE(EncodeFaceMaterials({0, 1, 4}, 4).ok());
  EXPECT_FALSE(EncodeFaceMaterials({}, 4).ok());
}

// ---- container ----

// The small test sequence with three materials: texture 0 (TEXR) and two
// TEXA; per-face ids on the first segment only.
EncodedSequence MakeMaterialSequence() {
  EncodedSequence s = testing::MakeTestSequence();
  s.extra_textures.push_back(EncodedTexture{"face.png", "image/png", "face texture bytes"});
  s.extra_textures.push_back(EncodedTexture{"hair.jpg", "image/jpeg", "hair texture bytes"});
  s.materials = {{"body", 0}, {"face", 1}, {"hair", 2}, {"eyes", kInvalidIndex}};
  EncodedBaseMesh& base = s.segments[0].base_mesh;
  std::vector<uint32_t> ids(base.mesh.triangles.size());
  for (size_t f = 0; f < ids.size(); ++f) ids[f] = static_cast<uint32_t>(f * 4 / ids.size());
  base.face_materials = *EncodeFaceMaterials(ids, 4);
  base.mesh.triangle_materials = ids;
  return s;
}

TEST(ContainerMaterials, RoundTripIsExactAndSaysVersion1_2) {
  const EncodedSequence s = MakeMaterialSequence();
  auto bytes = WriteContainer(s, ContainerOptions{/*verify=*/true});
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_EQ(static_cast<uint8_t>((*bytes)[9]), kFormatMinor);
  auto back = ReadContainer(*bytes);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  std::string diff;
  EXPECT_TRUE(Equal(s, *back, &diff)) << diff;
  EXPECT_TRUE(back->segments[1].base_mesh.mesh.triangle_materials.empty());
}

// A segment without FMAT in a sequence of several materials: every face has
// material 0, and the decoded OBJ names it (not a default name the MTL lacks).
TEST(ContainerMaterials, SegmentWithoutFaceMaterialsDecodesToMaterialZero) {
  EncodedSequence s = MakeMaterialSequence();
  ASSERT_TRUE(BindSegments(s).ok());
  auto frame = DecodeFrame(s, 3, ReconstructMethod::kSkin);  // segment 1
  ASSERT_TRUE(frame.ok());
  ASSERT_EQ(frame->materials.size(), 4u);
  EXPECT_TRUE(frame->triangle_materials.empty());
  TempDir dir;
  WriteOptions wo;
  wo.mtl_file_name = "material.mtl";
  ASSERT_TRUE(WriteFrame(*frame, dir.File("f.obj"), wo).ok());
  EXPECT_NE(ReadBytes(dir.File("f.obj")).find("usemtl body\n"), std::string::npos);
}

// Golden file of the material chunks (MATL, two TEXA, FMAT) beside the
// other 1.2 golden files; AMRG_UPDATE_GOLDEN=1 rewrites it on purpose.
TEST(ContainerMaterials, GoldenFileDecodesAndMatchesTheEncoder) {
  const std::string path = std::string(AMRG_SOURCE_DIR) + "/tests/golden/v" + std::to_string(kFormatMajor) + "." +
                           std::to_string(kFormatMinor) + "/container_materials.amrg";
  const std::string bytes = *WriteContainer(MakeMaterialSequence());
  if (std::getenv("AMRG_UPDATE_GOLDEN")) {
    WriteBytes(path, bytes);
    GTEST_SKIP() << "golden file rewritten: " << path;
  }
  const std::string golden = ReadBytes(path);
  ASSERT_FALSE(golden.empty()) << "missing " << path << " (AMRG_UPDATE_GOLDEN=1 creates it)";
  auto read = ReadContainer(golden);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  std::string diff;
  EXPECT_TRUE(Equal(MakeMaterialSequence(), *read, &diff)) << diff;
  EXPECT_TRUE(golden == bytes) << "the encoder's output changed: AMRG_UPDATE_GOLDEN=1 on purpose";
}

// What a 1.1 reader does with a 1.2 file: MATL, TEXA and FMAT are chunks
// it does not know, which it skips. Cut out, the rest must be a valid file
// that decodes with one material (TEXR on every face).
TEST(ContainerMaterials, WithoutTheNewChunksTheFileDecodesWithOneMaterial) {
  const std::string bytes = *WriteContainer(MakeMaterialSequence());
  auto chunks = ListChunks(bytes);
  ASSERT_TRUE(chunks.ok());
  std::string older = bytes.substr(0, 12);
  size_t skipped = 0;
  for (const ChunkInfo& c : *chunks) {
    if (c.type == "MATL" || c.type == "TEXA" || c.type == "FMAT") {
      ++skipped;
      continue;
    }
    older += bytes.substr(c.offset, c.length + 12);
  }
  EXPECT_EQ(skipped, 4u);  // MATL, 2 TEXA, 1 FMAT
  older = test::WithoutFrameIndex(older);  // it records the offsets before the cut
  auto seq = ReadContainer(older);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  std::string diff;
  EXPECT_TRUE(Equal(testing::MakeTestSequence(), *seq, &diff)) << diff;
}

TEST(ContainerMaterials, MisplacedOrInconsistentChunksAreRejected) {
  // The writer refuses what a reader would.
  EncodedSequence s = MakeMaterialSequence();
  s.materials[1].texture = 7;
  EXPECT_FALSE(WriteContainer(s).ok());
  s = MakeMaterialSequence();
  s.materials.resize(1);
  EXPECT_FALSE(WriteContainer(s).ok());
  s = MakeMaterialSequence();
  s.materials[2].name = "bad\nname";
  EXPECT_FALSE(WriteContainer(s).ok());
  s = MakeMaterialSequence();
  s.materials.clear();
  EXPECT_FALSE(WriteContainer(s).ok()) << "TEXA and FMAT without MATL";

  // Readers: FMAT whose ids exceed the material count (MATL of 2 entries).
  const std::string good = *WriteContainer(MakeMaterialSequence());
  s = MakeMaterialSequence();
  s.materials.resize(2);
  s.extra_textures.pop_back();
  s.segments[0].base_mesh.face_materials.clear();
  s.segments[0].base_mesh.mesh.triangle_materials.clear();
  std::string two = *WriteContainer(s);
  auto two_chunks = *ListChunks(two);
  auto good_chunks = *ListChunks(good);
  auto find = [](const std::vector<ChunkInfo>& list, const char* type) {
    return *std::find_if(list.begin(), list.end(), [&](const ChunkInfo& c) { return c.type == type; });
  };
  const ChunkInfo fmat = find(good_chunks, "FMAT");
  const ChunkInfo after_bmsh = find(two_chunks, "GRPH");
  std::string spliced = two.substr(0, after_bmsh.offset) + good.substr(fmat.offset, fmat.length + 12) +
                        two.substr(after_bmsh.offset);
  auto read = ReadContainer(spliced);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("FMAT"), std::string::npos) << read.status().message();

  // TEXA moved after the first SEGM: at that SEGM a material names a texture
  // that is not there yet.
  const ChunkInfo texa = find(good_chunks, "TEXA");
  const ChunkInfo segm = find(good_chunks, "SEGM");
  std::string late = good.substr(0, texa.offset) + good.substr(texa.offset + texa.length + 12, segm.offset + segm.length + 12 - (texa.offset + texa.length + 12)) +
                     good.substr(texa.offset, texa.length + 12) + good.substr(segm.offset + segm.length + 12);
  read = ReadContainer(late);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("names texture 2 of 2"), std::string::npos) << read.status().message();
}

// Every truncation of MATL / FMAT payloads (framing and CRC recomputed, so
// that the payload parsers see them) fails with an error naming the chunk.
TEST(ContainerMaterials, TruncatedNewChunksAreRejected) {
  const std::string good = *WriteContainer(MakeMaterialSequence());
  auto chunks = *ListChunks(good);
  for (const char* type : {"MATL", "FMAT"}) {
    const ChunkInfo c = *std::find_if(chunks.begin(), chunks.end(), [&](const ChunkInfo& x) { return x.type == type; });
    for (uint32_t n = 0; n < c.length; ++n) {
      std::string payload = good.substr(c.offset + 8, n);
      std::string chunk = std::string(type, 4);
      const uint32_t len = n;
      chunk.append(reinterpret_cast<const char*>(&len), 4);
      chunk += payload;
      uLong crc = crc32_z(0L, Z_NULL, 0);
      crc = crc32_z(crc, reinterpret_cast<const Bytef*>(type), 4);
      if (n) crc = crc32_z(crc, reinterpret_cast<const Bytef*>(payload.data()), n);
      const uint32_t crc32 = static_cast<uint32_t>(crc);
      chunk.append(reinterpret_cast<const char*>(&crc32), 4);
      const std::string cut = good.substr(0, c.offset) + chunk + good.substr(c.offset + c.length + 12);
      auto read = ReadContainer(cut);
      ASSERT_FALSE(read.ok()) << type << " payload cut to " << n << " bytes";
      EXPECT_NE(read.status().message().find(type), std::string::npos) << read.status().message();
    }
  }
}

// Random single-bit flips of a multi-material file: each is rejected or
// reads back as exactly the same sequence (a flip the CRC catches never
// reaches MATL / FMAT parsing; this also flips CRCs and framing).
TEST(ContainerMaterials, RandomBitFlipsFailOrReadBackIdentically) {
  const EncodedSequence s = MakeMaterialSequence();
  const std::string good = *WriteContainer(s);
  std::mt19937 rng(10);
  for (int i = 0; i < 400; ++i) {
    std::string bad = good;
    const size_t bit = rng() % (bad.size() * 8);
    bad[bit / 8] = static_cast<char>(bad[bit / 8] ^ (1 << (bit % 8)));
    auto read = ReadContainer(bad);
    if (!read.ok()) {
      EXPECT_FALSE(read.status().message().empty());
      continue;
    }
    std::string diff;
    EXPECT_TRUE(Equal(s, *read, &diff)) << "bit " << bit << ": " << diff;
  }
}

// ---- the codec end to end ----

struct MaterialFigure {
  std::string dir;
  std::vector<Frame> frames;  // as read back from the files
};

MaterialFigure WriteMaterialFigure(const TempDir& tmp, const std::string& name, bool remesh, int materials = 3) {
  SynthOptions options;
  options.frames = 3;
  options.triangles = 2500;
  options.texture = true;
  options.texture_size = 32;
  options.materials = materials;
  options.remesh = remesh;
  auto gen = FigureGenerator::Create(options);
  EXPECT_TRUE(gen.ok()) << gen.status().ToString();
  MaterialFigure out;
  out.dir = tmp.File(name);
  std::filesystem::create_directories(out.dir);
  WriteOptions wo;
  EXPECT_TRUE(WriteFigureMaterials(*gen, out.dir, &wo).ok());
  for (int t = 0; t < options.frames; ++t) {
    auto f = gen->MakeFrame(t);
    EXPECT_TRUE(f.ok());
    char file[64];
    std::snprintf(file, sizeof file, "/frame_%04d.obj", t);
    EXPECT_TRUE(WriteFrame(f->frame, out.dir + file, wo).ok());
    auto back = ReadFrame(out.dir + file);
    EXPECT_TRUE(back.ok());
    out.frames.push_back(std::move(back).value());
  }
  return out;
}

std::string MaterialOf(const Frame& f, size_t triangle) { return f.materials.at(f.triangle_material(triangle)).name; }

Vec3 CentroidOf(const Frame& f, size_t triangle) {
  const Triangle& t = f.triangles[triangle];
  return (f.positions[t[0]] + f.positions[t[1]] + f.positions[t[2]]) / 3.0;
}

// Encodes a frames directory and reads the bytes back, bound for decoding.
void EncodeAndRead(const std::string& dir, EncodeReport* rep, std::optional<EncodedSequence>* seq) {
  auto bytes = EncodeToBytes(dir, EncoderOptions{}, rep);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto read = ReadContainer(*bytes);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_TRUE(BindSegments(*read).ok());
  seq->emplace(std::move(read).value());
}

TEST(CodecMaterials, SynthFigureHasNMaterialsByBodyPart) {
  TempDir tmp;
  const MaterialFigure fig = WriteMaterialFigure(tmp, "fig", /*remesh=*/false);
  const Frame& f = fig.frames[0];
  ASSERT_EQ(f.materials.size(), 3u);
  ASSERT_EQ(f.triangle_materials.size(), f.triangles.size());
  std::map<uint32_t, size_t> count;
  for (uint32_t m : f.triangle_materials) ++count[m];
  for (const auto& [m, n] : count) EXPECT_GT(n, f.triangles.size() / 20) << "material " << m;
  // Each material's texture is its own.
  EXPECT_NE(ReadBytes(fig.dir + "/" + FigureTextureFile(0)), ReadBytes(fig.dir + "/" + FigureTextureFile(1)));
}

TEST(CodecMaterials, ConsistentSequenceKeepsEachFacesMaterialAndEveryTexture) {
  TempDir tmp;
  const MaterialFigure fig = WriteMaterialFigure(tmp, "fig", /*remesh=*/false);
  EncodeReport rep;
  std::optional<EncodedSequence> seq;
  ASSERT_NO_FATAL_FAILURE(EncodeAndRead(fig.dir, &rep, &seq));
  EXPECT_EQ(rep.consistent_frames, 3u);
  ASSERT_EQ(seq->materials.size(), 3u);
  // Every texture, byte for byte, under its name.
  for (const Material& m : SequenceMaterials(*seq)) {
    const EncodedTexture* t = nullptr;
    for (uint32_t k = 0; k < 3 && !t; ++k)
      if (SequenceTexture(*seq, k) && SequenceTexture(*seq, k)->file_name == m.texture_path) t = SequenceTexture(*seq, k);
    ASSERT_NE(t, nullptr) << m.name;
    EXPECT_EQ(t->bytes, ReadBytes(fig.dir + "/" + m.texture_path)) << m.name;
  }
  for (uint32_t t = 0; t < 3; ++t) {
    auto frame = DecodeFrame(*seq, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(frame.ok());
    const Frame& in = fig.frames[t];
    ASSERT_EQ(frame->triangles, in.triangles);
    for (size_t f = 0; f < in.triangles.size(); ++f)
      ASSERT_EQ(MaterialOf(*frame, f), MaterialOf(in, f)) << "frame " << t << " triangle " << f;
  }
}

TEST(CodecMaterials, RemeshedSequenceKeepsEachFacesMaterial) {
  TempDir tmp;
  const MaterialFigure fig = WriteMaterialFigure(tmp, "fig", /*remesh=*/true);
  EncodeReport rep;
  std::optional<EncodedSequence> seq;
  ASSERT_NO_FATAL_FAILURE(EncodeAndRead(fig.dir, &rep, &seq));
  EXPECT_EQ(rep.consistent_frames, 0u);
  // Each segment's base frame, decoded (Draco's order), against the input
  // frame it came from: a decoded triangle has the material of the input
  // triangle nearest to it (brute force, independent of the encoder's grid).
  for (const EncodedSegment& s : seq->segments) {
    auto frame = DecodeFrame(*seq, s.first_frame, ReconstructMethod::kSkin);
    ASSERT_TRUE(frame.ok());
    const Frame& in = fig.frames[s.first_frame];
    ASSERT_EQ(frame->triangle_materials.size(), frame->triangles.size());
    size_t same = 0;
    for (size_t f = 0; f < frame->triangles.size(); ++f) {
      const Vec3 c = CentroidOf(s.base_mesh.mesh, f);
      size_t best = 0;
      double best_d = 1e300;
      for (size_t g = 0; g < in.triangles.size(); ++g) {
        const double d = (CentroidOf(in, g) - c).squaredNorm();
        if (d < best_d) best_d = d, best = g;
      }
      same += MaterialOf(*frame, f) == MaterialOf(in, best);
    }
    EXPECT_EQ(same, frame->triangles.size()) << "segment at frame " << s.first_frame;
  }
}

TEST(CodecMaterials, EncoderWarnsOnceAboutMtlStatementsItDoesNotCarry) {
  TempDir tmp;
  const MaterialFigure fig = WriteMaterialFigure(tmp, "fig", /*remesh=*/false);
  WriteBytes(fig.dir + "/" + kFigureMtlFile, ReadBytes(fig.dir + "/" + kFigureMtlFile) + "map_Bump bump.png\n");
  EncodeReport rep;
  ASSERT_TRUE(EncodeToBytes(fig.dir, EncoderOptions{}, &rep).ok());
  size_t mentions = 0;
  for (const std::string& w : rep.warnings) mentions += w.find("map_Bump") != std::string::npos;
  EXPECT_EQ(mentions, 1u) << ::testing::PrintToString(rep.warnings);
}

TEST(CodecMaterials, GltfHasOnePrimitivePerMaterialEachWithItsTexture) {
  TempDir tmp;
  const MaterialFigure fig = WriteMaterialFigure(tmp, "fig", /*remesh=*/false);
  auto bytes = EncodeToBytes(fig.dir, EncoderOptions{});
  ASSERT_TRUE(bytes.ok());
  GltfReport report;
  auto glb = ExportGltfFromContainer(*bytes, GltfOptions{}, &report);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(glb->data()),
                                          static_cast<unsigned>(glb->size())))
      << err;
  ASSERT_EQ(model.meshes.size(), 1u);
  ASSERT_EQ(model.meshes[0].primitives.size(), 3u);
  ASSERT_EQ(model.materials.size(), 3u);
  EXPECT_EQ(model.images.size(), 3u);
  size_t triangles = 0;
  std::set<int> materials, textures;
  for (const tinygltf::Primitive& p : model.meshes[0].primitives) {
    triangles += model.accessors.at(p.indices).count / 3;
    materials.insert(p.material);
    textures.insert(model.materials.at(p.material).pbrMetallicRoughness.baseColorTexture.index);
    EXPECT_EQ(p.attributes.at("POSITION"), model.meshes[0].primitives[0].attributes.at("POSITION"));
  }
  EXPECT_EQ(triangles, fig.frames[0].triangles.size());
  EXPECT_EQ(materials.size(), 3u);
  EXPECT_EQ(textures.size(), 3u);
  for (size_t m = 0; m < 3; ++m) EXPECT_EQ(model.materials[m].name, fig.frames[0].materials[m].name);
}

// The tools end to end: amrg-synth --materials 3, amrg-encode (each warning
// once), amrg-decode -o: the MTL has the three materials, every texture is
// written byte for byte, every decoded frame's faces have their materials.
TEST(CliMaterials, SynthEncodeDecodeKeepsMaterialsAndTextures) {
  const std::string tools = AMRG_TOOLS_DIR;
  if (!std::filesystem::exists(tools + "/amrg-decode")) GTEST_SKIP() << "tools not built";
  TempDir tmp;
  const std::string in = tmp.File("in"), out = tmp.File("out"), amrg = tmp.File("seq.amrg");
  auto run = [&](const std::string& cmd) { return std::system((cmd + " > " + tmp.File("log") + " 2>&1").c_str()); };
  ASSERT_EQ(run(tools + "/amrg-synth " + in + " --frames 3 --triangles 2000 --materials 3 --texture-size 32"), 0)
      << ReadBytes(tmp.File("log"));
  // amrg-synth's MTL says only what the decoder writes back: no warning.
  ASSERT_EQ(run(tools + "/amrg-encode " + in + " -o " + amrg), 0) << ReadBytes(tmp.File("log"));
  EXPECT_EQ(ReadBytes(tmp.File("log")).find("warning:"), std::string::npos) << ReadBytes(tmp.File("log"));
  // A specular exponent and a bump map are not carried: said once, not per frame.
  WriteBytes(in + "/" + kFigureMtlFile, ReadBytes(in + "/" + kFigureMtlFile) + "Ns 10\nmap_Bump bump.png\n");
  ASSERT_EQ(run(tools + "/amrg-encode " + in + " -o " + amrg + " --force"), 0) << ReadBytes(tmp.File("log"));
  const std::string log = ReadBytes(tmp.File("log"));
  size_t warnings = 0;
  for (size_t p = 0; (p = log.find("warning: MTL statements not carried", p)) != std::string::npos; ++p) ++warnings;
  EXPECT_EQ(warnings, 1u) << log;
  EXPECT_NE(log.find("carried (the decoder writes its defaults): Ns, map_Bump\n"), std::string::npos) << log;
  ASSERT_EQ(run(tools + "/amrg-decode " + amrg + " -o " + out), 0) << ReadBytes(tmp.File("log"));
  const std::string mtl = ReadBytes(out + "/material.mtl");
  for (int k = 0; k < 3; ++k) {
    EXPECT_NE(mtl.find("newmtl " + FigureMaterialName(k) + "\n"), std::string::npos) << mtl;
    EXPECT_NE(mtl.find("map_Kd " + FigureTextureFile(k) + "\n"), std::string::npos) << mtl;
    EXPECT_EQ(ReadBytes(out + "/" + FigureTextureFile(k)), ReadBytes(in + "/" + FigureTextureFile(k)));
  }
  for (int t = 0; t < 3; ++t) {
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.obj", t);
    auto a = ReadFrame(in + name), b = ReadFrame(out + name);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a->triangles, b->triangles);
    ASSERT_EQ(b->materials.size(), 3u);
    for (size_t f = 0; f < a->triangles.size(); ++f) ASSERT_EQ(MaterialOf(*a, f), MaterialOf(*b, f)) << name << " " << f;
  }
}

}  // namespace
}  // namespace amrg

// Stage 1: sequence listing, frame reading (OBJ, PLY, gz) and writing.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>

#include "amrg/clean.h"
#include "amrg/io.h"
#include "test_util.h"

namespace amrg {
namespace {

using test::GzipBytes;
using test::TempDir;
using test::WriteBytes;

// ---------------------------------------------------------------------------
// Natural sort and ListFrames

TEST(NaturalSort, NumbersCompareByValue) {
  EXPECT_TRUE(NaturalLess("f2.obj", "f10.obj"));
  EXPECT_FALSE(NaturalLess("f10.obj", "f2.obj"));
  EXPECT_TRUE(NaturalLess("frame_0009.obj", "frame_0010.obj"));
  EXPECT_TRUE(NaturalLess("a9b", "a10a"));
  EXPECT_TRUE(NaturalLess("shot1_f9", "shot2_f1"));
  EXPECT_TRUE(NaturalLess("f99999999999999999999", "f100000000000000000000"));  // beyond 64 bits
}

TEST(NaturalSort, IsATotalOrderOnTies) {
  // Equal by value/case: exactly one direction holds, so sorting is deterministic.
  EXPECT_NE(NaturalLess("f02", "f2"), NaturalLess("f2", "f02"));
  EXPECT_NE(NaturalLess("Frame1", "frame1"), NaturalLess("frame1", "Frame1"));
  EXPECT_FALSE(NaturalLess("f2", "f2"));
  EXPECT_TRUE(NaturalLess("f", "f1"));
  EXPECT_TRUE(NaturalLess("B1", "c1"));  // case-insensitive letters
}

TEST(ListFrames, ReturnsMeshFilesInNaturalOrderAndIgnoresOthers) {
  TempDir dir;
  for (const char* n : {"f10.obj", "f2.OBJ", "f1.obj.gz", "notes.txt", ".hidden.obj", "f3.obj.tmp.12"}) {
    WriteBytes(dir.File(n), "x");
  }
  std::filesystem::create_directory(dir.File("sub.obj"));
  StatusOr<std::vector<std::string>> frames = ListFrames(dir.path());
  ASSERT_TRUE(frames.ok()) << frames.status().message();
  ASSERT_EQ(frames->size(), 3u);
  EXPECT_EQ((*frames)[0], dir.File("f1.obj.gz"));
  EXPECT_EQ((*frames)[1], dir.File("f2.OBJ"));
  EXPECT_EQ((*frames)[2], dir.File("f10.obj"));
}

TEST(ListFrames, FailsOnMissingEmptyOrMixedDirectory) {
  TempDir dir;
  EXPECT_EQ(ListFrames(dir.File("nope")).status().code(), StatusCode::kNotFound);
  WriteBytes(dir.File("readme.txt"), "x");
  EXPECT_EQ(ListFrames(dir.path()).status().code(), StatusCode::kInvalidData);
  WriteBytes(dir.File("a.obj"), "x");
  WriteBytes(dir.File("b.ply.gz"), "x");
  const Status s = ListFrames(dir.path()).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidData);
  EXPECT_NE(s.message().find("mixes"), std::string::npos) << s.message();
  EXPECT_EQ(ListFrames(dir.File("a.obj")).status().code(), StatusCode::kInvalidArgument);
}

TEST(MeshFormatFromPath, KnowsTheFourExtensions) {
  EXPECT_EQ(*MeshFormatFromPath("a/b.obj"), MeshFormat::kObj);
  EXPECT_EQ(*MeshFormatFromPath("b.OBJ.GZ"), MeshFormat::kObj);
  EXPECT_EQ(*MeshFormatFromPath("b.ply"), MeshFormat::kPly);
  EXPECT_EQ(*MeshFormatFromPath("b.ply.gz"), MeshFormat::kPly);
  EXPECT_FALSE(MeshFormatFromPath("b.stl").ok());
  EXPECT_FALSE(MeshFormatFromPath("b.gz").ok());
}

// ---------------------------------------------------------------------------
// OBJ

// A unit square as a quad with a UV seam along one edge, plus a triangle;
// positions that are not exact in float.
const char* kTexturedObj =
    "# test\n"
    "mtllib mat.mtl\n"
    "o thing\n"
    "v 0.1 0.2 0.3\n"
    "v 1.1 0.2 0.3\n"
    "v 1.1 1.2 0.3\n"
    "v 0.1 1.2 0.3\n"
    "v 0.6 0.7 1.3\n"
    "vt 0 0\n"
    "vt 1 0\n"
    "vt 1 1\n"
    "vt 0 1\n"
    "vt 0.5 0.5\n"
    "vn 0 0 1\n"
    "usemtl skin\n"
    "s 1\n"
    "f 1/1/1 2/2/1 3/3/1 4/4/1\n"
    "f 3/3 5/5 4/4\r\n";

const char* kTexturedMtl =
    "newmtl other\n"
    "map_Kd wrong.png\n"
    "newmtl skin\n"
    "Kd 1 1 1\n"
    "map_Kd -s 1 1 1 -bm 0.5 skin tex.png\n";

TEST(ReadObj, KeepsVertexOrderExactDoublesUvIndicesAndTexture) {
  TempDir dir;
  WriteBytes(dir.File("f.obj"), kTexturedObj);
  WriteBytes(dir.File("mat.mtl"), kTexturedMtl);
  WriteBytes(dir.File("skin tex.png"), "png");
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("f.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_EQ(f->vertex_count(), 5u);
  EXPECT_EQ(f->positions[0], Vec3(0.1, 0.2, 0.3));  // exact double, not float
  EXPECT_EQ(f->positions[4], Vec3(0.6, 0.7, 1.3));
  ASSERT_EQ(f->triangle_count(), 3u);
  EXPECT_EQ(f->triangles[0], (Triangle{0, 1, 2}));  // quad fanned from its first corner
  EXPECT_EQ(f->triangles[1], (Triangle{0, 2, 3}));
  EXPECT_EQ(f->triangles[2], (Triangle{2, 4, 3}));
  ASSERT_TRUE(f->has_uvs());
  EXPECT_EQ(f->uvs.size(), 5u);
  EXPECT_EQ(f->uv_triangles[1], (Triangle{0, 2, 3}));
  EXPECT_EQ(f->uv_triangles[2], (Triangle{2, 4, 3}));
  EXPECT_EQ(f->uvs[4], Vec2(0.5, 0.5));
  EXPECT_EQ(f->material_name, "skin");
  EXPECT_EQ(f->texture_path, dir.File("skin tex.png"));
  EXPECT_FALSE(f->has_colors());
  EXPECT_EQ(rep.file_vertices, 5u);
  EXPECT_EQ(rep.file_faces, 2u);
  EXPECT_EQ(rep.polygons_triangulated, 1u);
  EXPECT_EQ(rep.duplicated_vertices, 0u);
  EXPECT_EQ(rep.format, MeshFormat::kObj);
  // What the MTL holds beyond the used material's name and map_Kd file is
  // named (Kd 1 1 1 is what the decoder writes back: nothing lost).
  ASSERT_EQ(rep.warnings.size(), 2u) << ::testing::PrintToString(rep.warnings);
  EXPECT_EQ(rep.warnings[0], "MTL materials no face uses, not kept: 'other'");
  EXPECT_EQ(rep.warnings[1], "map_Kd options (-s, -o, -bm, ...) not carried");
}

TEST(ReadObj, GzippedFileGivesTheSameFrame) {
  TempDir dir;
  WriteBytes(dir.File("f.obj"), kTexturedObj);
  WriteBytes(dir.File("f.obj.gz"), GzipBytes(kTexturedObj));
  WriteBytes(dir.File("mat.mtl"), kTexturedMtl);
  StatusOr<Frame> a = ReadFrame(dir.File("f.obj"));
  ReadReport rep;
  StatusOr<Frame> b = ReadFrame(dir.File("f.obj.gz"), &rep);
  ASSERT_TRUE(a.ok() && b.ok()) << b.status().message();
  EXPECT_EQ(a->positions, b->positions);
  EXPECT_EQ(a->triangles, b->triangles);
  EXPECT_EQ(a->uvs, b->uvs);
  EXPECT_EQ(a->uv_triangles, b->uv_triangles);
  EXPECT_EQ(a->texture_path, b->texture_path);
  EXPECT_TRUE(rep.gzipped);
  EXPECT_EQ(rep.input_bytes, GzipBytes(kTexturedObj).size());
}

TEST(ReadObj, ResolvesNegativeIndicesAndReadsVertexColours) {
  TempDir dir;
  WriteBytes(dir.File("c.obj"),
             "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 0.5\n"
             "f -3 -2 -1\n");
  StatusOr<Frame> f = ReadFrame(dir.File("c.obj"));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->triangles[0], (Triangle{0, 1, 2}));
  ASSERT_TRUE(f->has_colors());
  EXPECT_EQ(f->colors[0], (Rgb8{255, 0, 0}));
  EXPECT_EQ(f->colors[2], (Rgb8{0, 0, 128}));
}

TEST(ReadObj, MissingMtlIsAWarningNotAnError) {
  TempDir dir;
  WriteBytes(dir.File("f.obj"), kTexturedObj);
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("f.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_TRUE(f->texture_path.empty());
  EXPECT_TRUE(f->has_uvs());
  ASSERT_EQ(rep.warnings.size(), 1u);
  EXPECT_NE(rep.warnings[0].find("mat.mtl"), std::string::npos);
}

TEST(ReadObj, FacesWithoutVtInATexturedFileGetOneExtraUv) {
  TempDir dir;
  WriteBytes(dir.File("m.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
                                "f 1 2 3\nf 2/2 4/1 3/3\n");
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("m.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_EQ(f->uv_triangles.size(), 2u);
  EXPECT_EQ(f->uvs.size(), 4u);
  EXPECT_EQ(f->uv_triangles[0], (Triangle{3, 3, 3}));
  EXPECT_EQ(f->uv_triangles[1], (Triangle{1, 0, 2}));
  EXPECT_EQ(rep.warnings.size(), 1u);
}

TEST(ReadObj, DropsTrianglesThatNameAVertexTwice) {
  TempDir dir;
  WriteBytes(dir.File("d.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 2 3\nf 2 4 3\n");
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("d.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  // The quad 1 2 2 3 fans into (1,2,2), dropped, and (1,2,3), kept.
  EXPECT_EQ(f->triangle_count(), 2u);
  EXPECT_EQ(rep.dropped_faces, 1u);
  EXPECT_EQ(rep.file_faces, 2u);
}

TEST(ReadObj, NonManifoldFaceGetsDuplicatedVerticesAndIsCounted) {
  // Three triangles on one edge (0,1): OpenMesh cannot add the third one.
  TempDir dir;
  WriteBytes(dir.File("nm.obj"),
             "v 0 0 0\nv 1 0 0\nv 0.5 1 0\nv 0.5 -1 0\nv 0.5 0 1\n"
             "f 1 2 3\nf 2 1 4\nf 1 2 5\n");
  ReadReport rep;
  testing::internal::CaptureStderr();
  StatusOr<Frame> f = ReadFrame(dir.File("nm.obj"), &rep);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");  // OpenMesh's omerr() is silenced
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(rep.nonmanifold_faces, 1u);
  EXPECT_EQ(rep.duplicated_vertices, 3u);
  EXPECT_EQ(rep.file_vertices, 5u);
  ASSERT_EQ(f->vertex_count(), 8u);
  // The file's vertices stay first and in order; the copies follow.
  EXPECT_EQ(f->triangles[0], (Triangle{0, 1, 2}));
  EXPECT_EQ(f->triangles[1], (Triangle{1, 0, 3}));
  EXPECT_EQ(f->triangles[2], (Triangle{5, 6, 7}));
  EXPECT_EQ(f->positions[5], f->positions[0]);
  EXPECT_EQ(f->positions[6], f->positions[1]);
  EXPECT_EQ(f->positions[7], f->positions[4]);
  // Welding by position undoes the copies: one non-manifold edge remains.
  StatusOr<CleanMesh> c = CleanFrame(*f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->positions.size(), 5u);
  EXPECT_EQ(c->report.nonmanifold_edges, 1u);
}

TEST(ReadObj, OrientationConflictIsTreatedLikeNonManifold) {
  // Second triangle repeats the first one's edge 0->1 in the same direction.
  TempDir dir;
  WriteBytes(dir.File("o.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nf 1 2 3\nf 1 2 4\n");
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("o.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(rep.nonmanifold_faces, 1u);
  EXPECT_EQ(f->vertex_count(), 7u);
}

TEST(ReadObj, NanCoordinatesAreLoadedAsTheyAre) {
  TempDir dir;
  WriteBytes(dir.File("n.obj"), "v nan 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 inf\nv 1 1 1\nf 1 2 3\nf 2 5 3\nf 2 4 5\n");
  StatusOr<Frame> f = ReadFrame(dir.File("n.obj"));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_TRUE(std::isnan(f->positions[0].x()));
  EXPECT_TRUE(std::isinf(f->positions[3].z()));
  EXPECT_EQ(f->triangle_count(), 3u);
  StatusOr<CleanMesh> c = CleanFrame(*f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->report.nonfinite_vertices, 2u);
  EXPECT_EQ(c->report.nonfinite_faces, 2u);
  EXPECT_EQ(c->triangles.size(), 1u);
}

struct BadObj {
  const char* name;
  const char* text;
  const char* expect;  // part of the message
};

TEST(ReadObj, MalformedFilesAreInvalidDataNamingFileAndLine) {
  const BadObj cases[] = {
      {"truncated_face", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2", "line 4"},
      {"truncated_vertex", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 1", "line 5"},
      {"bad_number", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", "line 2"},
      {"index_out_of_range", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", "line 5"},
      {"index_zero", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4"},
      {"vt_out_of_range", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n", "line 5"},
      {"no_faces", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"},
      {"empty", "", "no vertices"},
      {"not_a_mesh", "hello world\nthis is a text file\n", "no vertices"},
      {"binary", nullptr, "not a text OBJ"},  // bytes below
  };
  TempDir dir;
  for (const BadObj& c : cases) {
    const std::string path = dir.File(std::string(c.name) + ".obj");
    const std::string text = c.text ? std::string(c.text) : std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16);
    WriteBytes(path, text);
    StatusOr<Frame> f = ReadFrame(path);
    ASSERT_FALSE(f.ok()) << c.name;
    EXPECT_EQ(f.status().code(), StatusCode::kInvalidData) << c.name;
    EXPECT_NE(f.status().message().find(std::string(c.name) + ".obj"), std::string::npos) << f.status().message();
    EXPECT_NE(f.status().message().find(c.expect), std::string::npos) << c.name << ": " << f.status().message();
  }
}

TEST(ReadFrame, MissingFileIsNotFoundAndDirectoryIsAnError) {
  TempDir dir;
  EXPECT_EQ(ReadFrame(dir.File("none.obj")).status().code(), StatusCode::kNotFound);
  EXPECT_FALSE(ReadFrame(dir.path()).ok());
}

TEST(ReadFrame, TruncatedOrCorruptGzipIsInvalidData) {
  TempDir dir;
  const std::string gz = GzipBytes(kTexturedObj);
  WriteBytes(dir.File("t.obj.gz"), gz.substr(0, gz.size() / 2));
  Status s = ReadFrame(dir.File("t.obj.gz")).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidData);
  EXPECT_NE(s.message().find("truncated"), std::string::npos) << s.message();
  std::string bad = gz;
  for (size_t i = 12; i < 40 && i < bad.size(); ++i) bad[i] = char(bad[i] ^ 0x5a);
  WriteBytes(dir.File("c.obj.gz"), bad);
  EXPECT_EQ(ReadFrame(dir.File("c.obj.gz")).status().code(), StatusCode::kInvalidData);
}

// ---------------------------------------------------------------------------
// PLY

std::string PlyHeader(const std::string& format, size_t nv, size_t nf, const std::string& vertex_props,
                      const std::string& face_props = "property list uchar int vertex_indices\n") {
  return "ply\nformat " + format + " 1.0\ncomment test\nelement vertex " + std::to_string(nv) + "\n" +
         vertex_props + "element face " + std::to_string(nf) + "\n" + face_props + "end_header\n";
}

template <typename T>
void Put(std::string* s, T v, bool big_endian = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  s->append(b, sizeof(T));
}

const char* kXyzRgb =
    "property float x\nproperty float y\nproperty float z\n"
    "property uchar red\nproperty uchar green\nproperty uchar blue\n";

// Tetrahedron as a binary little-endian PLY with colours.
std::string BinaryTetraPly(size_t declared_vertices = 4, size_t declared_faces = 4) {
  std::string s = PlyHeader("binary_little_endian", declared_vertices, declared_faces, kXyzRgb);
  const float p[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1.5f}};
  for (int i = 0; i < 4; ++i) {
    for (float x : p[i]) Put(&s, x);
    s += char(10 * i);
    s += char(20);
    s += char(250);
  }
  const int f[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  for (const auto& t : f) {
    s += char(3);
    for (int v : t) Put(&s, int32_t(v));
  }
  return s;
}

TEST(ReadPly, BinaryLittleEndianWithColour) {
  TempDir dir;
  WriteBytes(dir.File("t.ply"), BinaryTetraPly());
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("t.ply"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(rep.format, MeshFormat::kPly);
  ASSERT_EQ(f->vertex_count(), 4u);
  ASSERT_EQ(f->triangle_count(), 4u);
  EXPECT_EQ(f->positions[3], Vec3(0, 0, 1.5));
  EXPECT_EQ(f->triangles[3], (Triangle{1, 2, 3}));
  ASSERT_TRUE(f->has_colors());
  EXPECT_EQ(f->colors[2], (Rgb8{20, 20, 250}));
  EXPECT_FALSE(f->has_uvs());
}

TEST(ReadPly, AsciiWithColourPolygonAndExtraElements) {
  TempDir dir;
  std::string s =
      "ply\nformat ascii 1.0\ncomment made by hand\nobj_info x\n"
      "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
      "property float nx\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
      "element face 1\nproperty uchar flags\nproperty list uchar uint vertex_indices\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\n"
      "end_header\n"
      "0.1 0 0 9 1 2 3 255\n1 0 0 9 4 5 6 255\n1 1 0 9 7 8 9 255\n0 1 0 9 10 11 12 255\n"
      "7 4 0 1 2 3\n"
      "0 1\n";
  WriteBytes(dir.File("a.ply"), s);
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("a.ply"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->positions[0], Vec3(0.1, 0, 0));  // double property stays double
  ASSERT_EQ(f->triangle_count(), 2u);
  EXPECT_EQ(f->triangles[1], (Triangle{0, 2, 3}));
  EXPECT_EQ(rep.polygons_triangulated, 1u);
  EXPECT_EQ(f->colors[3], (Rgb8{10, 11, 12}));
}

TEST(ReadPly, BinaryBigEndianWithDoubleAndUintIndices) {
  TempDir dir;
  std::string s = PlyHeader("binary_big_endian", 3, 1,
                            "property double x\nproperty double y\nproperty double z\n",
                            "property list uchar uint vertex_indices\n");
  const double p[3][3] = {{0.1, 0.2, 0.3}, {1, 0, 0}, {0, 1, 0}};
  for (const auto& v : p) {
    for (double x : v) Put(&s, x, true);
  }
  s += char(3);
  for (uint32_t v : {0u, 1u, 2u}) Put(&s, v, true);
  WriteBytes(dir.File("be.ply"), s);
  StatusOr<Frame> f = ReadFrame(dir.File("be.ply"));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->positions[0], Vec3(0.1, 0.2, 0.3));
  EXPECT_EQ(f->triangles[0], (Triangle{0, 1, 2}));
}

TEST(ReadPly, GzippedBinaryGivesTheSameFrame) {
  TempDir dir;
  WriteBytes(dir.File("t.ply.gz"), GzipBytes(BinaryTetraPly()));
  WriteBytes(dir.File("t.ply"), BinaryTetraPly());
  StatusOr<Frame> a = ReadFrame(dir.File("t.ply"));
  StatusOr<Frame> b = ReadFrame(dir.File("t.ply.gz"));
  ASSERT_TRUE(a.ok() && b.ok()) << b.status().message();
  EXPECT_EQ(a->positions, b->positions);
  EXPECT_EQ(a->triangles, b->triangles);
  EXPECT_EQ(a->colors, b->colors);
}

TEST(ReadPly, WrongElementCountsAndTruncationAreInvalidData) {
  TempDir dir;
  const std::string good = BinaryTetraPly();
  struct Case {
    const char* name;
    std::string bytes;
  } cases[] = {
      {"more_vertices_declared", BinaryTetraPly(5, 4)},
      {"fewer_vertices_declared", BinaryTetraPly(3, 4)},
      {"more_faces_declared", BinaryTetraPly(4, 6)},
      {"fewer_faces_declared", BinaryTetraPly(4, 3)},
      {"huge_count", BinaryTetraPly(4000000000u, 4)},
      {"truncated", good.substr(0, good.size() - 7)},
      {"header_only", good.substr(0, good.find("end_header"))},
      {"ascii_truncated", PlyHeader("ascii", 3, 1, "property float x\nproperty float y\nproperty float z\n") +
                              "0 0 0\n1 0 0\n0 1 0\n3 0 1"},
      {"ascii_bad_index", PlyHeader("ascii", 3, 1, "property float x\nproperty float y\nproperty float z\n") +
                              "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"},
      {"no_faces", PlyHeader("ascii", 3, 0, "property float x\nproperty float y\nproperty float z\n") +
                       "0 0 0\n1 0 0\n0 1 0\n"},
      {"no_xyz", PlyHeader("ascii", 1, 0, "property float q\n") + "0\n"},
  };
  for (const Case& c : cases) {
    const std::string path = dir.File(std::string(c.name) + ".ply");
    WriteBytes(path, c.bytes);
    StatusOr<Frame> f = ReadFrame(path);
    ASSERT_FALSE(f.ok()) << c.name;
    EXPECT_EQ(f.status().code(), StatusCode::kInvalidData) << c.name;
    EXPECT_NE(f.status().message().find(std::string(c.name) + ".ply"), std::string::npos) << f.status().message();
  }
}

TEST(ReadFrame, PlyContentIsReadAsPlyWhateverTheName) {
  TempDir dir;
  WriteBytes(dir.File("actually_ply.obj"), BinaryTetraPly());
  ReadReport rep;
  StatusOr<Frame> f = ReadFrame(dir.File("actually_ply.obj"), &rep);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->triangle_count(), 4u);
  EXPECT_EQ(rep.format, MeshFormat::kPly);
  EXPECT_EQ(rep.warnings.size(), 1u);
}

// ---------------------------------------------------------------------------
// Writing

Frame TexturedColouredFrame() {
  Frame f = test::MakeCube(1.0 / 3.0, Vec3(0.1, -2.7e-5, 1e6 / 7.0));
  f.positions[3] = Vec3(std::nextafter(0.25, 1.0), -1e-300, 123456789.123456789);
  for (size_t i = 0; i < f.positions.size(); ++i) f.colors.push_back(Rgb8{uint8_t(i * 30), uint8_t(255 - i), 7});
  for (int i = 0; i < 14; ++i) f.uvs.emplace_back(i / 13.0, 1.0 - i / 17.0);
  for (size_t t = 0; t < f.triangles.size(); ++t) {
    f.uv_triangles.push_back(Triangle{uint32_t(t % 14), uint32_t((t + 1) % 14), uint32_t((t + 5) % 14)});
  }
  return f;
}

TEST(WriteFrame, ObjRoundTripIsExact) {
  TempDir dir;
  const Frame f = TexturedColouredFrame();
  WriteOptions o;
  o.mtl_file_name = "seq.mtl";
  o.material_name = "skin";
  ASSERT_TRUE(WriteMtl(dir.File("seq.mtl"), "skin", "tex.jpg").ok());
  for (const char* name : {"r.obj", "r.obj.gz"}) {
    ASSERT_TRUE(WriteFrame(f, dir.File(name), o).ok());
    StatusOr<Frame> g = ReadFrame(dir.File(name));
    ASSERT_TRUE(g.ok()) << g.status().message();
    EXPECT_EQ(g->positions, f.positions) << name;  // shortest round-trip text: bit-exact
    EXPECT_EQ(g->triangles, f.triangles);
    EXPECT_EQ(g->uvs, f.uvs);
    EXPECT_EQ(g->uv_triangles, f.uv_triangles);
    EXPECT_EQ(g->colors, f.colors);
    EXPECT_EQ(g->material_name, "skin");
    EXPECT_EQ(g->texture_path, dir.File("tex.jpg"));
  }
  EXPECT_EQ(test::ListNames(dir.path()), (std::vector<std::string>{"r.obj", "r.obj.gz", "seq.mtl"}));
}

TEST(WriteFrame, PlyRoundTripKeepsFloatPositionsColoursAndCornerUvs) {
  TempDir dir;
  const Frame f = TexturedColouredFrame();
  for (bool binary : {true, false}) {
    for (const char* name : {"r.ply", "r.ply.gz"}) {
      WriteOptions o;
      o.format = MeshFormat::kPly;
      o.binary_ply = binary;
      ASSERT_TRUE(WriteFrame(f, dir.File(name), o).ok());
      StatusOr<Frame> g = ReadFrame(dir.File(name));
      ASSERT_TRUE(g.ok()) << g.status().message();
      ASSERT_EQ(g->vertex_count(), f.vertex_count());
      for (size_t i = 0; i < f.vertex_count(); ++i) {
        EXPECT_EQ(g->positions[i], f.positions[i].cast<float>().cast<double>()) << name << " v" << i;
      }
      EXPECT_EQ(g->triangles, f.triangles);
      EXPECT_EQ(g->colors, f.colors);
      ASSERT_EQ(g->uv_triangles.size(), f.uv_triangles.size());
      for (size_t t = 0; t < f.triangles.size(); ++t) {
        for (int c = 0; c < 3; ++c) {
          EXPECT_EQ(g->uvs[g->uv_triangles[t][c]], f.uvs[f.uv_triangles[t][c]].cast<float>().cast<double>());
        }
      }
    }
  }
}

TEST(WriteFrame, RefusesInconsistentFramesAndLeavesNothingBehind) {
  TempDir dir;
  Frame f = test::MakeCube();
  f.triangles.push_back(Triangle{0, 1, 8});
  EXPECT_EQ(WriteFrame(f, dir.File("bad.obj"), WriteOptions()).code(), StatusCode::kInvalidArgument);
  Frame g = test::MakeCube();
  g.colors.resize(3);
  EXPECT_EQ(WriteFrame(g, dir.File("bad.ply"), WriteOptions()).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(test::ListNames(dir.path()).empty());
  // Directory that does not exist: an I/O error, no temporary left.
  const Status s = WriteFrame(test::MakeCube(), dir.File("no/such/dir/x.obj"), WriteOptions());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_TRUE(test::ListNames(dir.path()).empty());
}

TEST(WriteFileAtomic, ReplacesContentAndLeavesNoTemporary) {
  TempDir dir;
  ASSERT_TRUE(WriteFileAtomic(dir.File("a.bin"), "first").ok());
  ASSERT_TRUE(WriteFileAtomic(dir.File("a.bin"), std::string("sec\0ond", 7)).ok());
  EXPECT_EQ(test::ReadBytes(dir.File("a.bin")), std::string("sec\0ond", 7));
  ASSERT_TRUE(WriteFileAtomic(dir.File("empty"), "").ok());
  EXPECT_EQ(test::ListNames(dir.path()), (std::vector<std::string>{"a.bin", "empty"}));
  // Target is a directory: rename fails, temporary removed.
  std::filesystem::create_directory(dir.File("d"));
  std::filesystem::create_directory(dir.File("d/x"));
  WriteBytes(dir.File("d/x/keep"), "k");
  EXPECT_FALSE(WriteFileAtomic(dir.File("d/x"), "data").ok());
  EXPECT_EQ(test::ListNames(dir.File("d")), (std::vector<std::string>{"x"}));
}

TEST(ReadFileMaybeGzip, PassesPlainBytesAndInflatesConcatenatedMembers) {
  TempDir dir;
  WriteBytes(dir.File("p"), "plain\n");
  EXPECT_EQ(*ReadFileMaybeGzip(dir.File("p")), "plain\n");
  WriteBytes(dir.File("g"), GzipBytes("hello ") + GzipBytes("world"));
  EXPECT_EQ(*ReadFileMaybeGzip(dir.File("g")), "hello world");
}

// ---------------------------------------------------------------------------
// Every frame of every shared sequence

struct SequenceExpectation {
  const char* name;
  size_t min_v, max_v, min_t, max_t;
  bool uvs;
  size_t uv_count;  // 0: not checked
};

struct SequenceStats {
  double ms_per_frame = 0;
  size_t max_degenerate = 0;
  size_t max_welded = 0;
};

void ReadWholeSequence(const SequenceExpectation& e, std::vector<std::string>* failures, SequenceStats* stats) {
  const std::string dir = test::SharedSequenceDir(e.name);
  if (dir.empty()) return;
  StatusOr<std::vector<std::string>> frames = ListFrames(dir);
  if (!frames.ok()) {
    failures->push_back(frames.status().message());
    return;
  }
  if (frames->size() != 60) failures->push_back(std::string(e.name) + ": " + std::to_string(frames->size()) + " frames");
  double total_ms = 0;
  for (size_t i = 0; i < frames->size(); ++i) {
    const std::string& path = (*frames)[i];
    if (path.find("frame_" + std::string(4 - std::to_string(i).size(), '0') + std::to_string(i)) ==
        std::string::npos) {
      failures->push_back(path + ": out of order at " + std::to_string(i));
    }
    ReadReport rep;
    const auto t0 = std::chrono::steady_clock::now();
    StatusOr<Frame> f = ReadFrame(path, &rep);
    total_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!f.ok()) {
      failures->push_back(f.status().message());
      continue;
    }
    auto fail = [&](const std::string& what) { failures->push_back(path + ": " + what); };
    if (f->vertex_count() < e.min_v || f->vertex_count() > e.max_v) fail("vertices " + std::to_string(f->vertex_count()));
    if (f->triangle_count() < e.min_t || f->triangle_count() > e.max_t) fail("triangles " + std::to_string(f->triangle_count()));
    // cesiumman's MTL says "Kd 0.8 0.8 0.8", which amrg does not carry: named, not a repair.
    const bool repaired = std::any_of(rep.warnings.begin(), rep.warnings.end(), [](const std::string& w) {
      return w.rfind("MTL statements not carried", 0) != 0;
    });
    if (rep.duplicated_vertices || rep.dropped_faces || repaired) fail("reader had to repair");
    if (f->has_uvs() != e.uvs) fail("uvs");
    if (e.uv_count && f->uvs.size() != e.uv_count) fail("uv count " + std::to_string(f->uvs.size()));
    if (e.uvs && !std::filesystem::exists(f->texture_path)) fail("texture " + f->texture_path);
    StatusOr<CleanMesh> c = CleanFrame(*f);
    if (!c.ok()) {
      fail(c.status().message());
      continue;
    }
    // The remeshed (_tvm) sequences hold a few coincident vertices: welded,
    // their faces become degenerate and are dropped. Allow 0.1 %.
    const CleanReport& cr = c->report;
    if (cr.components != 1 || cr.nonmanifold_edges || cr.degenerate_faces * 1000 > f->triangle_count() ||
        cr.duplicate_faces || cr.boundary_edges) {
      fail("clean: " + std::to_string(cr.components) + " components, " + std::to_string(cr.nonmanifold_edges) +
           " non-manifold edges, " + std::to_string(cr.degenerate_faces) + " degenerate faces, " +
           std::to_string(cr.boundary_edges) + " boundary edges");
    }
    stats->max_degenerate = std::max(stats->max_degenerate, cr.degenerate_faces);
    stats->max_welded = std::max(stats->max_welded, cr.welded_vertices);
  }
  stats->ms_per_frame = frames->empty() ? 0 : total_ms / double(frames->size());
}

TEST(SharedData, EveryFrameOfEverySequenceLoadsWithTheDocumentedCounts) {
  if (test::SharedDataDir().empty()) GTEST_SKIP() << "no ../shared/data";
  // From the data READMEs.
  const SequenceExpectation seqs[] = {
      {"cesiumman_walk", 2487, 2487, 4672, 4672, true, 2612},
      {"cesiumman_walk_tvm", 4732, 5068, 9460, 10132, true, 0},
      {"samba", 9971, 9971, 19938, 19938, false, 0},
      {"samba_tvm", 4952, 5218, 9908, 10432, false, 0},
  };
  // Two sequences at a time: also checks that ReadFrame is safe to call concurrently.
  std::vector<std::vector<std::string>> failures(4);
  std::vector<SequenceStats> stats(4);
  for (int pair = 0; pair < 2; ++pair) {
    std::thread a(ReadWholeSequence, std::cref(seqs[2 * pair]), &failures[2 * pair], &stats[2 * pair]);
    std::thread b(ReadWholeSequence, std::cref(seqs[2 * pair + 1]), &failures[2 * pair + 1], &stats[2 * pair + 1]);
    a.join();
    b.join();
  }
  for (int s = 0; s < 4; ++s) {
    for (const std::string& f : failures[s]) ADD_FAILURE() << f;
    RecordProperty(std::string(seqs[s].name) + "_read_ms_per_frame", std::to_string(stats[s].ms_per_frame));
    std::printf("  %-20s read %.1f ms/frame (2 threads), welded <= %zu vertices, degenerate <= %zu faces\n",
                seqs[s].name, stats[s].ms_per_frame, stats[s].max_welded, stats[s].max_degenerate);
  }
}

TEST(SharedData, CesiumManSeamsAreWeldedIntoOneClosedSurface) {
  const std::string dir = test::SharedSequenceDir("cesiumman_walk");
  if (dir.empty()) GTEST_SKIP() << "no cesiumman_walk";
  StatusOr<Frame> f = ReadFrame(dir + "/frame_0000.obj.gz");
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(test::CountBoundaryEdges(*f), 412u);  // README: UV seams split the surface
  StatusOr<CleanMesh> c = CleanFrame(*f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->report.boundary_edges, 0u);
  EXPECT_EQ(c->report.nonmanifold_edges, 0u);
  EXPECT_EQ(c->report.components, 1u);
  EXPECT_EQ(c->report.welded_vertices, f->vertex_count() - c->positions.size());
  // Closed genus 0 after welding: V - E + F = 2.
  const long long v = (long long)c->positions.size(), t = (long long)c->triangles.size();
  EXPECT_EQ(v - 3 * t / 2 + t, 2);
}

}  // namespace
}  // namespace amrg

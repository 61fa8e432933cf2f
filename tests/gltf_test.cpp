// glTF export (docs/GLTF.md): the .glb is loaded back with TinyGLTF and
// skinned here by the glTF 2.0 rules (node hierarchy, TRS animation
// samplers, joint matrix = world(joint) · inverseBind, at most four
// weights), independently of the exporter's code, and compared with the
// decoder's frames.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>

#include "amrg/codec.h"
#include "amrg/gltf.h"
#include "amrg/io.h"
#include "amrg/synth.h"
#include "amrg/texture.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::ReadBytes;
using test::TempDir;

// A walking figure as OBJ frames, textured or with vertex colours.
std::string WriteFigure(const TempDir& dir, const std::string& name, int frames, bool texture, bool colors,
                        uint64_t seed = 1) {
  SynthOptions options;
  options.frames = frames;
  options.triangles = 2500;
  options.texture = texture;
  options.texture_size = 64;
  options.vertex_colors = colors;
  options.seed = seed;
  auto gen = FigureGenerator::Create(options);
  EXPECT_TRUE(gen.ok()) << gen.status().ToString();
  const std::string out = dir.File(name);
  std::filesystem::create_directories(out);
  WriteOptions wo;
  if (texture) {
    EXPECT_TRUE(gen->WriteTexture(out + "/" + kFigureTextureFile).ok());
    EXPECT_TRUE(WriteMtl(out + "/" + kFigureMtlFile, kFigureMaterial, kFigureTextureFile).ok());
    wo.mtl_file_name = kFigureMtlFile;
    wo.material_name = kFigureMaterial;
  }
  for (int t = 0; t < frames; ++t) {
    auto f = gen->MakeFrame(t);
    EXPECT_TRUE(f.ok());
    char file[64];
    std::snprintf(file, sizeof file, "/frame_%04d.obj", t);
    EXPECT_TRUE(WriteFrame(f->frame, out + file, wo).ok());
  }
  return out;
}

EncodedSequence Decodable(const std::string& amrg_bytes) {
  auto seq = ReadContainer(amrg_bytes);
  EXPECT_TRUE(seq.ok()) << seq.status().ToString();
  EXPECT_TRUE(BindSegments(*seq).ok());
  return std::move(seq).value();
}

// ---- a minimal glTF evaluator, written from the specification ----

// Accessor elements as floats (normalised integers mapped to [0, 1]).
std::vector<std::vector<float>> ReadAccessor(const tinygltf::Model& m, int index) {
  const tinygltf::Accessor& a = m.accessors.at(index);
  const tinygltf::BufferView& v = m.bufferViews.at(a.bufferView);
  const unsigned char* base = m.buffers.at(v.buffer).data.data() + v.byteOffset + a.byteOffset;
  const int n = tinygltf::GetNumComponentsInType(a.type);
  const int size = tinygltf::GetComponentSizeInBytes(a.componentType);
  const size_t stride = v.byteStride ? v.byteStride : static_cast<size_t>(n * size);
  std::vector<std::vector<float>> out(a.count, std::vector<float>(n));
  for (size_t i = 0; i < a.count; ++i)
    for (int c = 0; c < n; ++c) {
      const unsigned char* p = base + i * stride + c * size;
      float x = 0;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: std::memcpy(&x, p, 4); break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: x = a.normalized ? p[0] / 255.0f : p[0]; break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t u;
          std::memcpy(&u, p, 2);
          x = a.normalized ? u / 65535.0f : u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
          uint32_t u;
          std::memcpy(&u, p, 4);
          x = static_cast<float>(u);
          break;
        }
        default: ADD_FAILURE() << "unexpected component type " << a.componentType;
      }
      out[i][c] = x;
    }
  return out;
}

struct Trs {
  Eigen::Vector3d t = Eigen::Vector3d::Zero(), s = Eigen::Vector3d::Ones();
  Eigen::Quaterniond r = Eigen::Quaterniond::Identity();
  Eigen::Matrix4d Matrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = r.normalized().toRotationMatrix() * s.asDiagonal();
    m.topRightCorner<3, 1>() = t;
    return m;
  }
};

// The value of sampler `s` at `time` (LINEAR: lerp / slerp; STEP: hold).
std::vector<double> Sample(const tinygltf::Model& m, const tinygltf::AnimationSampler& s, double time, bool rotation) {
  const auto in = ReadAccessor(m, s.input), out = ReadAccessor(m, s.output);
  size_t k = 0;
  while (k + 1 < in.size() && in[k + 1][0] <= time) ++k;
  std::vector<double> a(out[k].begin(), out[k].end());
  if (s.interpolation == "STEP" || k + 1 >= in.size() || time <= in[k][0]) return a;
  const double u = (time - in[k][0]) / (in[k + 1][0] - in[k][0]);
  std::vector<double> b(out[k + 1].begin(), out[k + 1].end());
  if (rotation) {
    Eigen::Quaterniond qa(a[3], a[0], a[1], a[2]), qb(b[3], b[0], b[1], b[2]);
    const Eigen::Quaterniond q = qa.slerp(u, qb);
    return {q.x(), q.y(), q.z(), q.w()};
  }
  for (size_t i = 0; i < a.size(); ++i) a[i] += u * (b[i] - a[i]);
  return a;
}

// Local transform of every node at `time`.
std::vector<Trs> Pose(const tinygltf::Model& m, double time) {
  std::vector<Trs> pose(m.nodes.size());
  for (size_t i = 0; i < m.nodes.size(); ++i) {
    const tinygltf::Node& n = m.nodes[i];
    EXPECT_TRUE(n.matrix.empty()) << "the exporter writes TRS";
    if (n.translation.size() == 3) pose[i].t = {n.translation[0], n.translation[1], n.translation[2]};
    if (n.rotation.size() == 4) pose[i].r = Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
    if (n.scale.size() == 3) pose[i].s = {n.scale[0], n.scale[1], n.scale[2]};
  }
  for (const tinygltf::Animation& a : m.animations)
    for (const tinygltf::AnimationChannel& c : a.channels) {
      const bool rot = c.target_path == "rotation";
      const std::vector<double> v = Sample(m, a.samplers.at(c.sampler), time, rot);
      Trs& p = pose.at(c.target_node);
      if (c.target_path == "translation") p.t = {v[0], v[1], v[2]};
      if (rot) p.r = Eigen::Quaterniond(v[3], v[0], v[1], v[2]);
      if (c.target_path == "scale") p.s = {v[0], v[1], v[2]};
    }
  return pose;
}

std::vector<Eigen::Matrix4d> WorldMatrices(const tinygltf::Model& m, const std::vector<Trs>& pose) {
  std::vector<int> parent(m.nodes.size(), -1);
  for (size_t i = 0; i < m.nodes.size(); ++i)
    for (int c : m.nodes[i].children) parent.at(c) = static_cast<int>(i);
  std::vector<Eigen::Matrix4d> world(m.nodes.size());
  for (size_t i = 0; i < m.nodes.size(); ++i) {
    Eigen::Matrix4d w = pose[i].Matrix();
    for (int p = parent[i]; p >= 0; p = parent[p]) w = pose[p].Matrix() * w;
    world[i] = w;
  }
  return world;
}

struct Loaded {
  tinygltf::Model model;
  int mesh_node(int segment) const {
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (model.nodes[i].name == "amrg_segment_" + std::to_string(segment) && model.nodes[i].mesh >= 0)
        return static_cast<int>(i);
    return -1;
  }
};

Loaded Load(const std::string& glb) {
  Loaded l;
  tinygltf::TinyGLTF loader;
  // Images are checked as bytes (bufferView, mimeType), not decoded.
  loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int,
                           void*) { return true; },
                        nullptr);
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromMemory(&l.model, &err, &warn, reinterpret_cast<const unsigned char*>(glb.data()),
                                              static_cast<unsigned>(glb.size()));
  EXPECT_TRUE(ok) << err;
  EXPECT_TRUE(warn.empty()) << warn;
  return l;
}

// Skinned positions of the mesh of `node` at `time`, by the glTF rules.
std::vector<Eigen::Vector3d> Skin(const tinygltf::Model& m, int node, double time) {
  const tinygltf::Node& n = m.nodes.at(node);
  const tinygltf::Skin& skin = m.skins.at(n.skin);
  const tinygltf::Primitive& prim = m.meshes.at(n.mesh).primitives.at(0);
  const auto pos = ReadAccessor(m, prim.attributes.at("POSITION"));
  const auto joints = ReadAccessor(m, prim.attributes.at("JOINTS_0"));
  const auto weights = ReadAccessor(m, prim.attributes.at("WEIGHTS_0"));
  const auto ibm = ReadAccessor(m, skin.inverseBindMatrices);
  const auto world = WorldMatrices(m, Pose(m, time));
  std::vector<Eigen::Matrix4d> joint(skin.joints.size());
  for (size_t j = 0; j < skin.joints.size(); ++j) {
    Eigen::Matrix4d inv;
    for (int k = 0; k < 16; ++k) inv(k % 4, k / 4) = ibm[j][k];  // column-major
    joint[j] = world[skin.joints[j]] * inv;
  }
  // Morph targets (the corrections) first, in the bind pose: weights from
  // the node's "weights" channel at `time`, else the mesh's defaults.
  std::vector<double> morph(m.meshes.at(n.mesh).weights);
  for (const tinygltf::Animation& a : m.animations)
    for (const tinygltf::AnimationChannel& c : a.channels)
      if (c.target_node == node && c.target_path == "weights") {
        const auto& sampler = a.samplers.at(c.sampler);
        const auto in = ReadAccessor(m, sampler.input), out = ReadAccessor(m, sampler.output);
        const size_t K = out.size() / in.size();
        EXPECT_EQ(K, prim.targets.size());
        size_t key = 0;
        while (key + 1 < in.size() && in[key + 1][0] <= time) ++key;
        const double u = key + 1 < in.size() && time > in[key][0] ? (time - in[key][0]) / (in[key + 1][0] - in[key][0]) : 0.0;
        morph.assign(K, 0.0);
        for (size_t k = 0; k < K; ++k)
          morph[k] = out[key * K + k][0] + (key + 1 < in.size() ? u * (out[(key + 1) * K + k][0] - out[key * K + k][0]) : 0.0);
      }
  EXPECT_EQ(morph.size(), prim.targets.size());
  std::vector<std::vector<std::vector<float>>> targets;
  for (const auto& target : prim.targets) targets.push_back(ReadAccessor(m, target.at("POSITION")));
  std::vector<Eigen::Vector3d> out(pos.size());
  for (size_t v = 0; v < pos.size(); ++v) {
    Eigen::Vector4d x(pos[v][0], pos[v][1], pos[v][2], 1.0);
    for (size_t k = 0; k < targets.size() && k < morph.size(); ++k)
      for (int a = 0; a < 3; ++a) x[a] += morph[k] * targets[k].at(v)[a];
    Eigen::Vector4d p = Eigen::Vector4d::Zero();
    double sum = 0;
    for (int i = 0; i < 4; ++i) {
      p += weights[v][i] * (joint.at(static_cast<size_t>(joints[v][i])) * x);
      sum += weights[v][i];
    }
    EXPECT_NEAR(sum, 1.0, 1e-6) << "vertex " << v;
    out[v] = p.head<3>();
  }
  return out;
}

// Largest distance between the glTF skin and the decoded frame, over the
// first V vertices and over every triangle corner (which covers the seam
// copies), as a share of the frame's bounding-box diagonal.
double SkinDeviation(const tinygltf::Model& m, int node, double time, const Frame& decoded) {
  const std::vector<Eigen::Vector3d> skinned = Skin(m, node, time);
  const auto indices = ReadAccessor(m, m.meshes.at(m.nodes.at(node).mesh).primitives.at(0).indices);
  EXPECT_GE(skinned.size(), decoded.positions.size());
  EXPECT_EQ(indices.size(), decoded.triangles.size() * 3);
  double worst = 0;
  for (size_t v = 0; v < decoded.positions.size(); ++v) worst = std::max(worst, (skinned[v] - decoded.positions[v]).norm());
  for (size_t f = 0; f < decoded.triangles.size() && 3 * f + 2 < indices.size(); ++f)
    for (int c = 0; c < 3; ++c) {
      const size_t g = static_cast<size_t>(indices[3 * f + c][0]);
      worst = std::max(worst, (skinned.at(g) - decoded.positions[decoded.triangles[f][c]]).norm());
    }
  return worst / BoundingBoxDiagonal(decoded.positions);
}

TEST(Gltf, SkinnedByTheGltfRulesItIsTheDecodedSequence) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, "textured", 10, /*texture=*/true, /*colors=*/false);
  EncoderOptions eo;
  eo.fps = 25;
  auto bytes = EncodeToBytes(frames, eo);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const EncodedSequence seq = Decodable(*bytes);
  ASSERT_EQ(seq.segments.size(), 1u);
  GltfReport report;
  GltfOptions options;
  options.morph_max_error_pct = 0.002;  // the corrections within 2e-5 of the diagonal
  auto glb = ExportGltfFromContainer(*bytes, options, &report);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  EXPECT_EQ(report.corrected_segments, 1u) << "the figure has one consistent segment with corrections";
  EXPECT_GT(report.morph_targets, 0u);
  EXPECT_LE(report.morph_targets, seq.frame_count);
  EXPECT_EQ(report.morph_capped_segments, 0u);
  EXPECT_LE(report.morph_max_error_pct, 0.002);
  EXPECT_EQ(report.fps, 25.0);
  EXPECT_FALSE(report.fps_assumed);
  EXPECT_EQ(report.bytes, glb->size());
  EXPECT_EQ(glb->substr(0, 4), "glTF");

  const Loaded l = Load(*glb);
  const tinygltf::Model& m = l.model;
  ASSERT_EQ(m.meshes.size(), 1u);
  ASSERT_EQ(m.skins.size(), 1u);
  ASSERT_EQ(m.animations.size(), 1u);
  const int node = l.mesh_node(0);
  ASSERT_GE(node, 0);
  const tinygltf::Skin& skin = m.skins[0];
  EXPECT_EQ(skin.joints.size(), report.joints);
  EXPECT_EQ(skin.joints.size(), seq.segments[0].tracks.node_count + 1u) << "one joint per tracked node + the root";
  // Every joint but the segment root gets a translation and a rotation channel
  // with one key per frame; the mesh node one for its morph weights.
  EXPECT_EQ(m.animations[0].channels.size(), 2 * (skin.joints.size() - 1) + 1);
  EXPECT_EQ(m.animations[0].channels.back().target_path, "weights");
  EXPECT_EQ(ReadAccessor(m, m.animations[0].samplers[0].input).size(), seq.frame_count);
  EXPECT_EQ(m.animations[0].samplers[0].interpolation, "LINEAR");

  // The joints form one tree under the segment root.
  std::vector<int> parent(m.nodes.size(), -1);
  for (size_t i = 0; i < m.nodes.size(); ++i)
    for (int c : m.nodes[i].children) parent.at(c) = static_cast<int>(i);
  for (int j : skin.joints) {
    int top = j;
    while (parent[top] >= 0) top = parent[top];
    EXPECT_EQ(top, skin.joints[0]) << "joint " << j;
  }

  // The texture is the container's, byte for byte; UVs are the decoded
  // corners' with v flipped (glTF's origin is the top left).
  ASSERT_EQ(m.images.size(), 1u);
  const tinygltf::BufferView& iv = m.bufferViews.at(m.images[0].bufferView);
  EXPECT_EQ(m.images[0].mimeType, "image/png");
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(m.buffers[0].data.data() + iv.byteOffset), iv.byteLength),
            seq.texture->bytes);
  auto frame0 = DecodeFrame(seq, 0, ReconstructMethod::kSkin, /*pose_only=*/true);
  ASSERT_TRUE(frame0.ok());
  const tinygltf::Primitive& prim = m.meshes[0].primitives[0];
  const auto uv = ReadAccessor(m, prim.attributes.at("TEXCOORD_0"));
  const auto indices = ReadAccessor(m, prim.indices);
  ASSERT_TRUE(frame0->has_uvs());
  double uv_error = 0;
  for (size_t f = 0; f < frame0->triangles.size(); ++f)
    for (int c = 0; c < 3; ++c) {
      const auto& g = uv.at(static_cast<size_t>(indices[3 * f + c][0]));
      const Vec2& want = frame0->uvs[frame0->uv_triangles[f][c]];
      uv_error = std::max({uv_error, std::fabs(g[0] - want.x()), std::fabs(g[1] - (1.0 - want.y()))});
    }
  EXPECT_LT(uv_error, 1e-6);

  // Every frame, at its keyframe time: within 1e-4 of the diagonal of the
  // corrected decode (float32 rounding and the 2e-5 morph tolerance: the
  // decoder's skin is this skin). Halfway between two frames the glTF
  // interpolates; that is not a decoded frame, so only sanity is checked there.
  double worst = 0;
  for (uint32_t t = 0; t < seq.frame_count; ++t) {
    auto decoded = DecodeFrame(seq, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(decoded.ok());
    const double dev = SkinDeviation(m, node, t / 25.0, *decoded);
    worst = std::max(worst, dev);
    EXPECT_LT(dev, 1e-4) << "frame " << t;
  }
  std::cout << "[ glTF ] " << report.joints << " joints, " << report.vertices << " vertices (" << report.seam_copies
            << " seam copies), " << glb->size() << " bytes; largest deviation from the decoder " << worst
            << " of the diagonal\n";
  auto mid = DecodeFrame(seq, 4, ReconstructMethod::kSkin);
  EXPECT_LT(SkinDeviation(m, node, 4.5 / 25.0, *mid), 0.05);
}

// The corrections as morph targets: at the default tolerance the glTF is
// within it of the corrected decode in every frame, with fewer targets than
// frames; without targets (the pose layer alone) it is not.
TEST(Gltf, MorphTargetsCarryTheCorrectionsWithinTheTolerance) {
  TempDir dir;
  auto bytes = EncodeToBytes(WriteFigure(dir, "morph", 16, /*texture=*/true, /*colors=*/false), EncoderOptions{});
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const EncodedSequence seq = Decodable(*bytes);
  ASSERT_TRUE(seq.segments.at(0).corrections.has_value());
  const double base_diagonal = BoundingBoxDiagonal(seq.segments[0].base_mesh.mesh.positions);
  auto worst_deviation = [&](const std::string& glb) {
    const Loaded l = Load(glb);
    double worst = 0;
    for (uint32_t t = 0; t < seq.frame_count; ++t) {
      auto decoded = DecodeFrame(seq, t, ReconstructMethod::kSkin);
      EXPECT_TRUE(decoded.ok());
      // SkinDeviation divides by the frame's diagonal; the tolerance is of the base's.
      worst = std::max(worst, SkinDeviation(l.model, l.mesh_node(0), t / 30.0, *decoded) *
                                  BoundingBoxDiagonal(decoded->positions) / base_diagonal);
    }
    return worst;
  };
  GltfReport with;
  auto glb = ExportGltfFromContainer(*bytes, {}, &with);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  EXPECT_EQ(with.corrected_segments, 1u);
  EXPECT_GT(with.morph_targets, 0u);
  EXPECT_LE(with.morph_targets, seq.frame_count);
  EXPECT_LE(with.morph_max_error_pct, GltfOptions{}.morph_max_error_pct);
  const double deviation = worst_deviation(*glb);
  EXPECT_LE(deviation, GltfOptions{}.morph_max_error_pct / 100.0 + 1e-5);
  EXPECT_LE(deviation, with.morph_max_error_pct / 100.0 + 1e-5) << "the report bounds what is drawn";

  // A reduced basis (4 targets for 16 frames; at 0.02 % the quantised
  // corrections need about one per frame, their rounding is not low-rank):
  // the report says how far it leaves the glTF, and that bounds what is drawn.
  GltfOptions capped;
  capped.max_morph_targets = 4;
  GltfReport reduced;
  auto reduced_glb = ExportGltfFromContainer(*bytes, capped, &reduced);
  ASSERT_TRUE(reduced_glb.ok()) << reduced_glb.status().ToString();
  EXPECT_EQ(reduced.morph_targets, 4u);
  const double reduced_deviation = worst_deviation(*reduced_glb);
  EXPECT_LE(reduced_deviation, reduced.morph_max_error_pct / 100.0 + 1e-5) << "the report bounds what is drawn";
  EXPECT_GT(reduced_deviation, deviation);

  GltfOptions none;
  none.max_morph_targets = 0;
  GltfReport without;
  auto pose = ExportGltfFromContainer(*bytes, none, &without);
  ASSERT_TRUE(pose.ok());
  EXPECT_EQ(without.morph_targets, 0u);
  const double pose_deviation = worst_deviation(*pose);
  EXPECT_GT(pose_deviation, 4 * deviation) << "the corrections are what the targets carry";
  EXPECT_LT(reduced_deviation, pose_deviation) << "4 targets already carry part of them";
  EXPECT_NEAR(pose_deviation, without.morph_max_error_pct / 100.0, 2e-5) << "pose-only: the report is the correction";
  EXPECT_LT(pose->size(), glb->size());
  std::cout << "[ glTF ] " << with.morph_targets << " morph targets for " << seq.frame_count << " frames: within "
            << deviation << " of the diagonal (pose layer alone " << pose_deviation << "), " << glb->size() << " vs "
            << pose->size() << " bytes\n";
}

TEST(Gltf, VertexColoursUnknownFpsAndTheCli) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, "colored", 4, /*texture=*/false, /*colors=*/true);
  auto bytes = EncodeToBytes(frames, EncoderOptions{});  // fps unknown
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  GltfReport report;
  auto glb = ExportGltfFromContainer(*bytes, {}, &report);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  EXPECT_TRUE(report.fps_assumed);
  EXPECT_EQ(report.fps, 30.0);
  const Loaded l = Load(*glb);
  const tinygltf::Primitive& prim = l.model.meshes.at(0).primitives.at(0);
  ASSERT_TRUE(prim.attributes.count("COLOR_0"));
  EXPECT_FALSE(prim.attributes.count("TEXCOORD_0"));
  EXPECT_TRUE(l.model.images.empty());
  const EncodedSequence seq = Decodable(*bytes);
  auto f0 = DecodeFrame(seq, 0, ReconstructMethod::kSkin, /*pose_only=*/true);
  ASSERT_TRUE(f0.ok());
  const auto colors = ReadAccessor(l.model, prim.attributes.at("COLOR_0"));
  // COLOR_0 is linear; the decoded colours are sRGB-encoded bytes.
  auto srgb_to_linear = [](uint8_t b) {
    const double c = b / 255.0;
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
  };
  for (size_t v = 0; v < f0->colors.size(); ++v) {
    ASSERT_NEAR(colors[v][0], srgb_to_linear(f0->colors[v].r), 1e-4) << v;
    ASSERT_NEAR(colors[v][1], srgb_to_linear(f0->colors[v].g), 1e-4) << v;
    ASSERT_NEAR(colors[v][2], srgb_to_linear(f0->colors[v].b), 1e-4) << v;
    ASSERT_EQ(colors[v][3], 1.0f) << v;
  }
  EXPECT_LT(SkinDeviation(l.model, l.mesh_node(0), 3 / 30.0, *DecodeFrame(seq, 3, ReconstructMethod::kSkin)), 3e-4);

  // amrg-decode --gltf writes the same bytes, atomically, and refuses to
  // overwrite without --force.
  const std::string tool = std::string(AMRG_TOOLS_DIR) + "/amrg-decode";
  if (!std::filesystem::exists(tool)) GTEST_SKIP() << "amrg-decode not built";
  test::WriteBytes(dir.File("c.amrg"), *bytes);
  const std::string cmd = "'" + tool + "' '" + dir.File("c.amrg") + "' --gltf '" + dir.File("c.glb") + "' -q";
  ASSERT_EQ(std::system((cmd + " > /dev/null 2>&1").c_str()), 0);
  EXPECT_EQ(ReadBytes(dir.File("c.glb")), *glb);
  EXPECT_NE(std::system((cmd + " > /dev/null 2>&1").c_str()), 0) << "overwrote without --force";
  EXPECT_EQ(std::system((cmd + " --force > /dev/null 2>&1").c_str()), 0);
}

// Two segments (two encodings joined): one mesh + skin per segment, and each
// is visible (root scale 1) only during its own frames.
TEST(Gltf, SegmentsAreShownOnlyDuringTheirFrames) {
  TempDir dir;
  auto a = EncodeToBytes(WriteFigure(dir, "a", 4, true, false, 1), EncoderOptions{});
  auto b = EncodeToBytes(WriteFigure(dir, "b", 5, true, false, 2), EncoderOptions{});
  ASSERT_TRUE(a.ok() && b.ok());
  auto joined = ReadContainer(*a);
  auto second = ReadContainer(*b);
  ASSERT_TRUE(joined.ok() && second.ok());
  EncodedSegment s = second->segments.at(0);
  s.first_frame = joined->frame_count;
  joined->segments.push_back(std::move(s));
  joined->frame_count += second->frame_count;
  joined->fps = 10;
  joined->frame_names.clear();
  auto bytes = WriteContainer(*joined);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const EncodedSequence seq = Decodable(*bytes);
  auto glb = ExportGltfFromContainer(*bytes);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  const Loaded l = Load(*glb);
  const tinygltf::Model& m = l.model;
  ASSERT_EQ(m.meshes.size(), 2u);
  ASSERT_EQ(m.skins.size(), 2u);
  ASSERT_EQ(m.animations.size(), 1u);
  for (uint32_t t = 0; t < seq.frame_count; ++t) {
    const int segment = t < 4 ? 0 : 1;
    const std::vector<Trs> pose = Pose(m, t / 10.0);
    for (int k = 0; k < 2; ++k) {
      const int root = m.skins[k].joints[0];
      EXPECT_EQ(pose[root].s.x(), k == segment ? 1.0 : 0.0) << "frame " << t << ", segment " << k;
    }
    auto decoded = DecodeFrame(seq, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(decoded.ok());
    EXPECT_LT(SkinDeviation(m, l.mesh_node(segment), t / 10.0, *decoded), 3e-4) << "frame " << t;
    EXPECT_EQ(m.nodes[l.mesh_node(segment)].extras.Get("amrg").Get("first_frame").GetNumberAsInt(),
              segment == 0 ? 0 : 4);
  }
}

// glTF images are PNG or JPEG: another stored format goes through the
// caller's transcoder (amrg-encode passes OpenImageIO's) or is refused.
TEST(Gltf, TextureThatIsNeitherPngNorJpegIsTranscodedOrRefused) {
  TempDir dir;
  auto bytes = EncodeToBytes(WriteFigure(dir, "t", 3, true, false), EncoderOptions{});
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EncodedSequence seq = Decodable(*bytes);
  const std::string png = seq.texture->bytes;
  seq.texture->file_name = "skin.tga";
  seq.texture->bytes = "\x00\x00\x02 not a real TGA";
  auto refused = ExportGltf(seq);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kUnsupported);
  EXPECT_NE(refused.status().message().find("skin.tga is neither PNG nor JPEG"), std::string::npos)
      << refused.status().message();

  const std::string fake_jpeg = "\xff\xd8\xff\xe0 a JPEG from the transcoder";
  GltfOptions options;
  std::string seen;
  options.texture_to_jpeg = [&](const EncodedTexture& t) -> StatusOr<std::string> {
    seen = t.file_name;
    return fake_jpeg;
  };
  GltfReport report;
  auto glb = ExportGltf(seq, options, &report);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  EXPECT_EQ(seen, "skin.tga");
  EXPECT_TRUE(report.texture_transcoded);
  const Loaded l = Load(*glb);
  ASSERT_EQ(l.model.images.size(), 1u);
  EXPECT_EQ(l.model.images[0].mimeType, "image/jpeg");
  const tinygltf::BufferView& iv = l.model.bufferViews.at(l.model.images[0].bufferView);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(l.model.buffers[0].data.data() + iv.byteOffset), iv.byteLength),
            fake_jpeg);

  // The transcoder amrg-encode passes, on real image bytes.
  auto jpeg = TranscodeTextureBytesToJpeg(png, "texture.png", 90);
  ASSERT_TRUE(jpeg.ok()) << jpeg.status().ToString();
  EXPECT_EQ(jpeg->substr(0, 3), "\xff\xd8\xff");
  EXPECT_FALSE(TranscodeTextureBytesToJpeg("garbage", "x.tga", 90).ok());
}

// cesiumman_walk's OBJ repeats positions at its UV seams. The normals are
// summed over the welded surface, so copies at one position get one normal
// (no crease along the seams), and every normal is unit length.
TEST(Gltf, NormalsAreUnitAndEqualAtDuplicatedPositions) {
  const std::string src = test::SharedSequenceDir("cesiumman_walk");
  if (src.empty()) GTEST_SKIP() << "../shared/data/cesiumman_walk absent";
  TempDir dir;
  const std::string frames = dir.File("frames");
  std::filesystem::create_directories(frames);
  for (const char* f : {"frame_0000.obj.gz", "frame_0001.obj.gz", "material.mtl", "tex_Image_0.jpg"})
    std::filesystem::create_symlink(src + "/" + f, frames + "/" + f);
  auto bytes = EncodeToBytes(frames, EncoderOptions{});
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto glb = ExportGltfFromContainer(*bytes);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  const Loaded l = Load(*glb);
  const tinygltf::Primitive& prim = l.model.meshes.at(0).primitives.at(0);
  const auto pos = ReadAccessor(l.model, prim.attributes.at("POSITION"));
  const auto nrm = ReadAccessor(l.model, prim.attributes.at("NORMAL"));
  std::map<std::vector<float>, std::vector<float>> normal_at;
  size_t shared = 0;
  for (size_t v = 0; v < pos.size(); ++v) {
    const double len = std::sqrt(nrm[v][0] * nrm[v][0] + nrm[v][1] * nrm[v][1] + nrm[v][2] * nrm[v][2]);
    ASSERT_NEAR(len, 1.0, 1e-6) << v;
    auto [it, added] = normal_at.emplace(pos[v], nrm[v]);
    if (added) continue;
    ++shared;
    ASSERT_EQ(it->second, nrm[v]) << "vertex " << v << " shares its position but not its normal";
  }
  EXPECT_GT(shared, 100u) << "the test needs a mesh with duplicated positions";
}

TEST(Gltf, RefusesWhatItCannotExport) {
  EncodedSequence empty;
  EXPECT_EQ(ExportGltf(empty).status().code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(ExportGltfFromContainer("not a container").ok());

  TempDir dir;
  auto bytes = EncodeToBytes(WriteFigure(dir, "r", 2, false, false), EncoderOptions{});
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto unbound = ReadContainer(*bytes);
  ASSERT_TRUE(unbound.ok());
  auto e = ExportGltf(*unbound);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("not bound"), std::string::npos) << e.status().message();
  EncodedSequence bad = Decodable(*bytes);
  bad.segments[0].base_mesh.mesh.triangles[7][1] = 1u << 30;
  e = ExportGltf(bad);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), StatusCode::kInvalidData);
  EXPECT_NE(e.status().message().find("triangle 7 has an index out of range"), std::string::npos)
      << e.status().message();
  EncodedSequence fps = Decodable(*bytes);
  GltfOptions no_fps;
  no_fps.fallback_fps = 0;
  EXPECT_EQ(ExportGltf(fps, no_fps).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace amrg

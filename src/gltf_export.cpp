// Export stage: EncodedSequence → one skinned, animated .glb (see gltf.h and
// docs/GLTF.md). The glTF document is built as a tinygltf::Model and written
// by TinyGLTF; this file only decides what goes in it.
#include "amrg/gltf.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <queue>
#include <sstream>
#include <unordered_map>

#include <tiny_gltf.h>

#include "amrg/clean.h"
#include "amrg/codec.h"
#include "amrg/corrections.h"
#include "amrg/frame_patch.h"
#include "amrg/metrics.h"
#include "amrg/materials.h"
#include "amrg/reconstruct.h"
#include "gltf_morph.h"

namespace amrg {
namespace {

constexpr int kArrayBuffer = 34962;         // GL_ARRAY_BUFFER
constexpr int kElementArrayBuffer = 34963;  // GL_ELEMENT_ARRAY_BUFFER

// One growing binary buffer; every view starts 4-byte aligned (glTF requires
// accessor offsets aligned to their component size).
class BufferBuilder {
 public:
  explicit BufferBuilder(tinygltf::Model* model) : model_(model) {
    model_->buffers.emplace_back();
  }

  // Appends `bytes` as a new buffer view; returns its index.
  int AddView(const void* data, size_t size, int target) {
    std::vector<unsigned char>& buf = model_->buffers[0].data;
    while (buf.size() % 4) buf.push_back(0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buf.size();
    view.byteLength = size;
    if (target) view.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    buf.insert(buf.end(), p, p + size);
    model_->bufferViews.push_back(view);
    return static_cast<int>(model_->bufferViews.size() - 1);
  }

  // A tightly packed accessor over a new view. `type`: TINYGLTF_TYPE_*;
  // `component`: TINYGLTF_COMPONENT_TYPE_*. min/max are set when given.
  template <typename T>
  int AddAccessor(const std::vector<T>& values, int components_per_element, int type, int component, int target,
                  bool normalized = false, bool with_bounds = false) {
    tinygltf::Accessor a;
    a.bufferView = AddView(values.data(), values.size() * sizeof(T), target);
    a.byteOffset = 0;
    a.componentType = component;
    a.type = type;
    a.normalized = normalized;
    a.count = values.size() / components_per_element;
    if (with_bounds && a.count > 0) {
      a.minValues.assign(components_per_element, std::numeric_limits<double>::infinity());
      a.maxValues.assign(components_per_element, -std::numeric_limits<double>::infinity());
      for (size_t i = 0; i < values.size(); ++i) {
        const size_t c = i % components_per_element;
        a.minValues[c] = std::min<double>(a.minValues[c], values[i]);
        a.maxValues[c] = std::max<double>(a.maxValues[c], values[i]);
      }
    }
    model_->accessors.push_back(a);
    return static_cast<int>(model_->accessors.size() - 1);
  }

 private:
  tinygltf::Model* model_;
};

bool IsPng(const std::string& b) { return b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0; }
bool IsJpeg(const std::string& b) { return b.size() >= 3 && std::memcmp(b.data(), "\xff\xd8\xff", 3) == 0; }

// The texture as PNG or JPEG bytes (glTF core allows only these two).
StatusOr<std::pair<std::string, std::string>> GltfImage(const EncodedTexture& texture, const GltfOptions& options,
                                                        bool* transcoded) {
  if (IsPng(texture.bytes)) return std::make_pair(texture.bytes, std::string("image/png"));
  if (IsJpeg(texture.bytes)) return std::make_pair(texture.bytes, std::string("image/jpeg"));
  if (!options.texture_to_jpeg)
    return Unsupported("glTF export: texture " + texture.file_name +
                       " is neither PNG nor JPEG (glTF takes only these); export with amrg-encode --gltf, which "
                       "transcodes it, or store it as JPEG (amrg-encode --texture-quality)");
  AMRG_ASSIGN_OR_RETURN(std::string jpeg, options.texture_to_jpeg(texture));
  if (!IsJpeg(jpeg)) return Internal("glTF export: the texture transcoder returned no JPEG");
  *transcoded = true;
  return std::make_pair(std::move(jpeg), std::string("image/jpeg"));
}

// Vertex colours in OBJ/PLY files are sRGB-encoded; glTF's COLOR_0 is
// linear (three.js drew them far too light until this conversion).
uint16_t LinearFromSrgb(uint8_t value) {
  const double c = value / 255.0;
  const double linear = c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
  return static_cast<uint16_t>(std::lround(linear * 65535.0));
}

// μ position of a node for ordering: the lower end of its interval at its level.
double NodeMu(const GraphNode& n) { return std::ldexp(static_cast<double>(n.interval), -static_cast<int>(n.level)); }

// The joints of a segment: every tracked node, ordered and parented breadth
// first over the graph from the lowest-μ node of each connected part.
// parent[i] is a joint index, or -1 for the segment root.
struct JointTree {
  std::vector<uint32_t> node;  // joint → node
  std::vector<int> parent;     // joint → parent joint, -1 = the segment root
};

JointTree BuildJointTree(const EncodedSegment& segment) {
  const uint32_t n = segment.tracks.node_count;
  const auto adj = NodeNeighbors(segment.graph);
  std::vector<uint32_t> order;  // candidate roots: lowest μ first, then index
  for (uint32_t k = 0; k < n; ++k) order.push_back(k);
  auto mu = [&](uint32_t k) { return k < segment.graph.nodes.size() ? NodeMu(segment.graph.nodes[k]) : 0.0; };
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return mu(a) < mu(b); });
  JointTree tree;
  std::vector<int> joint_of(n, -1);
  for (uint32_t root : order) {
    if (joint_of[root] >= 0) continue;
    std::queue<uint32_t> queue;
    joint_of[root] = static_cast<int>(tree.node.size());
    tree.node.push_back(root);
    tree.parent.push_back(-1);
    queue.push(root);
    while (!queue.empty()) {
      const uint32_t k = queue.front();
      queue.pop();
      if (k >= adj.size()) continue;
      for (uint32_t j : adj[k]) {
        if (j >= n || joint_of[j] >= 0) continue;
        joint_of[j] = static_cast<int>(tree.node.size());
        tree.node.push_back(j);
        tree.parent.push_back(joint_of[k]);
        queue.push(j);
      }
    }
  }
  return tree;
}

tinygltf::Value AmrgExtras(std::map<std::string, tinygltf::Value> fields) {
  tinygltf::Value::Object amrg;
  for (auto& [k, v] : fields) amrg[k] = std::move(v);
  tinygltf::Value::Object root;
  root["amrg"] = tinygltf::Value(std::move(amrg));
  return tinygltf::Value(std::move(root));
}

// The mesh, skin, joint nodes and animation channels of one segment.
Status ExportSegment(const EncodedSequence& sequence, size_t segment_index, double fps, int material,
                     const GltfOptions& options, tinygltf::Model* model, BufferBuilder* buffers, tinygltf::Animation* animation,
                     GltfReport* report) {
  const EncodedSegment& segment = sequence.segments[segment_index];
  // A segment whose corrections are on its subdivided base mesh (CORS)
  // exports that mesh, so that the morph targets carry them; the pose layer
  // of its base mesh is the same surface, sampled more finely.
  const Frame& base = segment.corrections ? segment.CorrectedMesh() : segment.base_mesh.mesh;
  const SkinBinding& binding = segment.corrections ? segment.CorrectedBinding() : segment.binding;
  const size_t V = base.positions.size();
  if (binding.vertices.size() != V)
    return InvalidArgument("glTF export: segment " + std::to_string(segment_index) + " is not bound (BindSegments)");
  if (segment.tracks.frame_count != segment.frame_count || segment.tracks.node_count > segment.graph.nodes.size())
    return InvalidData("glTF export: segment " + std::to_string(segment_index) + " has inconsistent tracks");
  const bool uvs = base.has_uvs() && !base.uvs.empty();
  for (size_t f = 0; f < base.triangles.size(); ++f)
    for (int c = 0; c < 3; ++c) {
      const bool bad_uv =
          uvs && (f >= base.uv_triangles.size() || base.uv_triangles[f][c] >= base.uvs.size());
      if (base.triangles[f][c] >= V || bad_uv)
        return InvalidData("glTF export: segment " + std::to_string(segment_index) + " triangle " + std::to_string(f) +
                           " has an index out of range");
    }

  // ---- vertices: 0..V-1 as decoded, then one copy per extra UV at seams ----
  std::vector<uint32_t> source(V);  // glTF vertex → base vertex
  std::vector<uint32_t> uv_of(V, 0);
  for (uint32_t v = 0; v < V; ++v) source[v] = v;
  std::vector<uint32_t> indices;
  indices.reserve(base.triangles.size() * 3);
  if (uvs) {
    std::vector<char> has_uv(V, 0);
    std::unordered_map<uint64_t, uint32_t> copy_of;  // (vertex, uv) → glTF vertex
    for (size_t f = 0; f < base.triangles.size(); ++f) {
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = base.triangles[f][c], uv = base.uv_triangles[f][c];
        if (!has_uv[v]) {
          has_uv[v] = 1;
          uv_of[v] = uv;
        }
        if (uv_of[v] == uv) {
          indices.push_back(v);
          continue;
        }
        const uint64_t key = (uint64_t{v} << 32) | uv;
        auto [it, added] = copy_of.emplace(key, static_cast<uint32_t>(source.size()));
        if (added) {
          source.push_back(v);
          uv_of.push_back(uv);
        }
        indices.push_back(it->second);
      }
    }
  } else {
    for (const Triangle& t : base.triangles) indices.insert(indices.end(), t.begin(), t.end());
  }
  const size_t G = source.size();

  // Area-weighted normals of the base mesh (skinned by the engine with the
  // joints), summed over the welded surface: a file that duplicates
  // positions at UV seams would otherwise show its seams as creases.
  AMRG_ASSIGN_OR_RETURN(const CleanMesh welded, CleanFrame(base));
  std::vector<Vec3> welded_normal(welded.positions.size(), Vec3::Zero());
  for (const Triangle& t : welded.triangles) {
    const Vec3 n =
        (welded.positions[t[1]] - welded.positions[t[0]]).cross(welded.positions[t[2]] - welded.positions[t[0]]);
    for (uint32_t w : t) welded_normal[w] += n;
  }
  std::vector<Vec3> normal(V, Vec3::Zero());
  for (size_t v = 0; v < V; ++v)
    if (welded.frame_to_welded[v] != kInvalidIndex) normal[v] = welded_normal[welded.frame_to_welded[v]];

  std::vector<float> positions, normals, texcoords, weights;
  std::vector<uint16_t> colors;  // linear, 16-bit: 8-bit linear would band in dark tones
  positions.reserve(G * 3);
  normals.reserve(G * 3);
  for (uint32_t g = 0; g < G; ++g) {
    const uint32_t v = source[g];
    for (int a = 0; a < 3; ++a) positions.push_back(static_cast<float>(base.positions[v][a]));
    const double len = normal[v].norm();
    const Vec3 n = len > 0 && std::isfinite(len) ? Vec3(normal[v] / len) : Vec3(0, 0, 1);
    Eigen::Vector3f nf = n.cast<float>();
    nf.normalize();
    normals.insert(normals.end(), {nf.x(), nf.y(), nf.z()});
    if (uvs) {
      const Vec2& uv = base.uvs[uv_of[g]];
      texcoords.push_back(static_cast<float>(uv.x()));
      texcoords.push_back(static_cast<float>(1.0 - uv.y()));  // glTF's v axis points down
    }
    if (base.has_colors()) {
      const Rgb8& c = base.colors[v];
      for (uint8_t channel : {c.r, c.g, c.b}) colors.push_back(LinearFromSrgb(channel));
      colors.push_back(65535);
    }
  }

  // ---- joints: node 0 of the skin is the segment root ----
  const JointTree tree = BuildJointTree(segment);
  const size_t J = tree.node.size() + 1;  // + the segment root
  if (J > 65536)
    return Unsupported("glTF export: segment " + std::to_string(segment_index) + " has " + std::to_string(J) +
                       " joints; JOINTS_0 holds at most 65536");
  std::vector<int> joint_of_node(segment.tracks.node_count, -1);
  for (size_t i = 0; i < tree.node.size(); ++i) joint_of_node[tree.node[i]] = static_cast<int>(i + 1);
  std::vector<uint16_t> joints16;
  joints16.reserve(G * 4);
  weights.reserve(G * 4);
  for (uint32_t g = 0; g < G; ++g) {
    std::array<SkinInfluence, SkinBinding::kMaxInfluences> in = binding.vertices[source[g]];
    std::stable_sort(in.begin(), in.end(), [](const SkinInfluence& a, const SkinInfluence& b) { return a.weight > b.weight; });
    double total = 0;
    for (const SkinInfluence& i : in)
      if (i.weight > 0 && i.node < joint_of_node.size()) total += i.weight;
    if (total == 0) {  // the decoder leaves such a vertex where it is: the root joint does too
      if (g < V) ++report->static_vertices;
      joints16.insert(joints16.end(), {0, 0, 0, 0});
      weights.insert(weights.end(), {1.0f, 0.0f, 0.0f, 0.0f});
      continue;
    }
    float sum = 0;
    for (const SkinInfluence& i : in) {
      const bool on = i.weight > 0 && i.node < joint_of_node.size();
      joints16.push_back(on ? static_cast<uint16_t>(joint_of_node[i.node]) : 0);
      const float w = on ? static_cast<float>(i.weight / total) : 0.0f;
      weights.push_back(w);
      sum += w;
    }
    weights[weights.size() - 4] += 1.0f - sum;  // exact float sum 1 (the validator checks it)
  }

  // ---- the mesh ----
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.material = material;
  prim.attributes["POSITION"] = buffers->AddAccessor(positions, 3, TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT,
                                                     kArrayBuffer, false, true);
  prim.attributes["NORMAL"] =
      buffers->AddAccessor(normals, 3, TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, kArrayBuffer);
  if (uvs)
    prim.attributes["TEXCOORD_0"] =
        buffers->AddAccessor(texcoords, 2, TINYGLTF_TYPE_VEC2, TINYGLTF_COMPONENT_TYPE_FLOAT, kArrayBuffer);
  if (!colors.empty())
    prim.attributes["COLOR_0"] = buffers->AddAccessor(colors, 4, TINYGLTF_TYPE_VEC4,
                                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, kArrayBuffer, true);
  if (J <= 256) {
    std::vector<uint8_t> joints8(joints16.begin(), joints16.end());
    prim.attributes["JOINTS_0"] = buffers->AddAccessor(joints8, 4, TINYGLTF_TYPE_VEC4,
                                                       TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, kArrayBuffer);
  } else {
    prim.attributes["JOINTS_0"] = buffers->AddAccessor(joints16, 4, TINYGLTF_TYPE_VEC4,
                                                       TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, kArrayBuffer);
  }
  prim.attributes["WEIGHTS_0"] =
      buffers->AddAccessor(weights, 4, TINYGLTF_TYPE_VEC4, TINYGLTF_COMPONENT_TYPE_FLOAT, kArrayBuffer);
  // Corrections: morph targets over the same vertices (a seam copy moves
  // like its source), weighted per frame by the animation below.
  MorphTargets morph;
  if (segment.corrections) {
    const double diagonal = BoundingBoxDiagonal(base.positions);
    AMRG_ASSIGN_OR_RETURN(morph, CorrectionMorphTargets(segment, options.morph_max_error_pct / 100.0 * diagonal,
                                                        options.max_morph_targets));
    ++report->corrected_segments;
    report->morph_targets += morph.targets.size();
    const bool capped = morph.max_error - morph.blend_error > options.morph_max_error_pct / 100.0 * diagonal;
    if (capped) ++report->morph_capped_segments;
    report->morph_blend_limited += morph.blend_limited;
    report->morph_blend_error_pct = std::max(report->morph_blend_error_pct, 100.0 * morph.blend_error / diagonal);
    report->morph_max_error_pct = std::max(report->morph_max_error_pct, 100.0 * morph.max_error / diagonal);
    std::vector<float> target(G * 3);
    for (const std::vector<float>& displacement : morph.targets) {
      for (size_t g = 0; g < G; ++g)
        for (int a = 0; a < 3; ++a) target[3 * g + a] = displacement[3 * size_t{source[g]} + a];
      prim.targets.push_back({{"POSITION", buffers->AddAccessor(target, 3, TINYGLTF_TYPE_VEC3,
                                                                TINYGLTF_COMPONENT_TYPE_FLOAT, kArrayBuffer, false,
                                                                true)}});
    }
  }
  auto add_indices = [&](const std::vector<uint32_t>& list) {
    if (G <= 65535) {
      std::vector<uint16_t> idx16(list.begin(), list.end());
      return buffers->AddAccessor(idx16, 1, TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                  kElementArrayBuffer);
    }
    return buffers->AddAccessor(list, 1, TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                                kElementArrayBuffer);
  };
  tinygltf::Mesh mesh;
  mesh.name = "amrg_segment_" + std::to_string(segment_index);
  if (sequence.materials.size() > 1 && base.triangle_materials.size() == base.triangles.size()) {
    // Several materials: one primitive per material its triangles use, all
    // over the same vertex attributes; glTF material m is material m.
    std::vector<std::vector<uint32_t>> by_material(sequence.materials.size());
    for (size_t f = 0; f < base.triangles.size(); ++f) {
      const uint32_t m = base.triangle_materials[f];
      if (m >= by_material.size())
        return InvalidData("glTF export: segment " + std::to_string(segment_index) + " triangle " + std::to_string(f) +
                           " has a material out of range");
      by_material[m].insert(by_material[m].end(), indices.begin() + 3 * f, indices.begin() + 3 * f + 3);
    }
    for (size_t m = 0; m < by_material.size(); ++m) {
      if (by_material[m].empty()) continue;
      tinygltf::Primitive part = prim;
      part.material = static_cast<int>(m);
      part.indices = add_indices(by_material[m]);
      mesh.primitives.push_back(part);
    }
  } else {
    prim.indices = add_indices(indices);
    mesh.primitives.push_back(prim);
  }
  const uint32_t T = segment.frame_count;
  const size_t K = morph.targets.size();
  for (size_t k = 0; k < K; ++k) mesh.weights.push_back(morph.weights[k]);  // the rest pose is frame 0
  model->meshes.push_back(mesh);

  // Joint nodes: the root first, then the tree. The node's rest transform is
  // its frame-0 local transform.
  const int first_node = static_cast<int>(model->nodes.size());
  auto node_index = [&](int joint) { return first_node + joint; };  // joint 0 = root
  model->nodes.resize(model->nodes.size() + J);
  tinygltf::Node& root = model->nodes[node_index(0)];
  root.name = "amrg_segment_" + std::to_string(segment_index) + "_root";
  for (size_t i = 0; i < tree.node.size(); ++i) {
    tinygltf::Node& node = model->nodes[node_index(static_cast<int>(i + 1))];
    node.name = "s" + std::to_string(segment_index) + "_node_" + std::to_string(tree.node[i]);
    const int parent = tree.parent[i] < 0 ? 0 : tree.parent[i] + 1;
    model->nodes[node_index(parent)].children.push_back(node_index(static_cast<int>(i + 1)));
  }

  std::vector<float> times(T);
  for (uint32_t t = 0; t < T; ++t) times[t] = static_cast<float>((segment.first_frame + t) / fps);
  const int time_accessor =
      buffers->AddAccessor(times, 1, TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_FLOAT, 0, false, true);

  std::vector<float> inverse_bind(J * 16, 0.0f);
  for (size_t j = 0; j < J; ++j)
    for (int d = 0; d < 4; ++d) inverse_bind[j * 16 + d * 5] = 1.0f;
  // Keys of every joint, frame by frame: the decoder's own node transforms
  // (NodeTransforms), one frame at a time so that memory is the output's.
  // World: translate(p_k(t)) · R_k(t); local to the parent P: R_P^T R_k and
  // R_P^T (p_k(t) − p_P(t)).
  const size_t tree_joints = tree.node.size();
  std::vector<std::vector<float>> translation(tree_joints, std::vector<float>(T * 3));
  std::vector<std::vector<float>> rotation(tree_joints, std::vector<float>(T * 4));
  std::vector<Eigen::Quaterniond> previous(tree_joints, Eigen::Quaterniond::Identity());
  for (uint32_t t = 0; t < T; ++t) {
    const std::vector<RigidTransform> world = NodeTransforms(segment.tracks, segment.graph, t);
    for (size_t i = 0; i < tree_joints; ++i) {
      const RigidTransform& w = world[tree.node[i]];
      if (t == 0)  // inverse bind: translate(−p_k(0))
        for (int a = 0; a < 3; ++a) inverse_bind[(i + 1) * 16 + 12 + a] = static_cast<float>(-w.from[a]);
      Mat3 r = w.rotation;
      Vec3 x = w.to;
      if (tree.parent[i] >= 0) {
        const RigidTransform& wp = world[tree.node[tree.parent[i]]];
        r = wp.rotation.transpose() * w.rotation;
        x = wp.rotation.transpose() * (w.to - wp.to);
      }
      Eigen::Quaterniond q(r);
      q.normalize();
      if (t > 0 && q.dot(previous[i]) < 0) q.coeffs() = -q.coeffs();  // the short way for LINEAR
      previous[i] = q;
      for (int a = 0; a < 3; ++a) translation[i][t * 3 + a] = static_cast<float>(x[a]);
      Eigen::Vector4f qf(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()),
                         static_cast<float>(q.w()));
      qf.normalize();
      for (int a = 0; a < 4; ++a) rotation[i][t * 4 + a] = qf[a];
    }
  }
  for (size_t i = 0; i < tree_joints; ++i) {
    tinygltf::Node& node = model->nodes[node_index(static_cast<int>(i + 1))];
    node.translation = {translation[i][0], translation[i][1], translation[i][2]};
    node.rotation = {rotation[i][0], rotation[i][1], rotation[i][2], rotation[i][3]};
    for (const char* path : {"translation", "rotation"}) {
      const bool is_t = std::strcmp(path, "translation") == 0;
      tinygltf::AnimationSampler sampler;
      sampler.input = time_accessor;
      sampler.output =
          is_t ? buffers->AddAccessor(translation[i], 3, TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, 0)
               : buffers->AddAccessor(rotation[i], 4, TINYGLTF_TYPE_VEC4, TINYGLTF_COMPONENT_TYPE_FLOAT, 0);
      sampler.interpolation = "LINEAR";
      animation->samplers.push_back(sampler);
      tinygltf::AnimationChannel channel;
      channel.sampler = static_cast<int>(animation->samplers.size() - 1);
      channel.target_node = node_index(static_cast<int>(i + 1));
      channel.target_path = path;
      animation->channels.push_back(channel);
    }
    report->keyframes += 2 * T;
  }

  // Visibility of the segment: its root's scale, 1 during its frames, else 0.
  // The switches sit half a frame before the segment's first frame and after
  // its last one: a key exactly at a frame's time would, stored as float32,
  // land after an engine's double time for that frame and show the wrong
  // segment there.
  if (sequence.segments.size() > 1) {
    std::vector<float> key_times, scales;
    auto key = [&](double time, float s) {
      key_times.push_back(static_cast<float>(time));
      scales.insert(scales.end(), {s, s, s});
    };
    if (segment.first_frame > 0) key(0.0, 0.0f);
    key(segment.first_frame > 0 ? (segment.first_frame - 0.5) / fps : 0.0, 1.0f);
    if (segment.first_frame + segment.frame_count < sequence.frame_count)
      key((segment.first_frame + segment.frame_count - 0.5) / fps, 0.0f);
    if (segment.first_frame > 0) root.scale = {0.0, 0.0, 0.0};
    tinygltf::AnimationSampler sampler;
    sampler.input =
        buffers->AddAccessor(key_times, 1, TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_FLOAT, 0, false, true);
    sampler.output = buffers->AddAccessor(scales, 3, TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, 0);
    sampler.interpolation = "STEP";
    animation->samplers.push_back(sampler);
    tinygltf::AnimationChannel channel;
    channel.sampler = static_cast<int>(animation->samplers.size() - 1);
    channel.target_node = node_index(0);
    channel.target_path = "scale";
    animation->channels.push_back(channel);
  }

  tinygltf::Skin skin;
  skin.name = mesh.name;
  skin.skeleton = node_index(0);
  for (size_t j = 0; j < J; ++j) skin.joints.push_back(node_index(static_cast<int>(j)));
  skin.inverseBindMatrices =
      buffers->AddAccessor(inverse_bind, 16, TINYGLTF_TYPE_MAT4, TINYGLTF_COMPONENT_TYPE_FLOAT, 0);
  model->skins.push_back(skin);

  tinygltf::Node mesh_node;
  mesh_node.name = mesh.name;
  mesh_node.mesh = static_cast<int>(model->meshes.size() - 1);
  mesh_node.skin = static_cast<int>(model->skins.size() - 1);
  mesh_node.extras = AmrgExtras({{"first_frame", tinygltf::Value(static_cast<int>(segment.first_frame))},
                                 {"frame_count", tinygltf::Value(static_cast<int>(segment.frame_count))}});
  model->nodes.push_back(mesh_node);
  const int mesh_node_index = static_cast<int>(model->nodes.size() - 1);
  if (K > 0) {
    tinygltf::AnimationSampler sampler;
    sampler.input = time_accessor;
    sampler.output = buffers->AddAccessor(morph.weights, 1, TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_FLOAT, 0);
    sampler.interpolation = "LINEAR";
    animation->samplers.push_back(sampler);
    tinygltf::AnimationChannel channel;
    channel.sampler = static_cast<int>(animation->samplers.size() - 1);
    channel.target_node = mesh_node_index;
    channel.target_path = "weights";
    animation->channels.push_back(channel);
    report->keyframes += T;
  }
  model->scenes[0].nodes.push_back(mesh_node_index);
  model->scenes[0].nodes.push_back(node_index(0));

  report->joints += J;
  report->vertices += G;
  report->seam_copies += G - V;
  report->triangles += base.triangles.size();
  return Status::Ok();
}

}  // namespace


StatusOr<std::string> ExportGltf(const EncodedSequence& sequence, const GltfOptions& options, GltfReport* report) {
  GltfReport local;
  GltfReport& r = report ? *report : local;
  r = GltfReport{};
  if (sequence.segments.empty() || sequence.frame_count == 0) return InvalidArgument("glTF export: no frames");
  if (!(options.fallback_fps > 0)) return InvalidArgument("glTF export: fallback fps must be > 0");
  if (!(options.morph_max_error_pct > 0))
    return InvalidArgument("glTF export: the morph target tolerance must be > 0 % of the diagonal");
  const bool fps_known = sequence.fps > 0 && std::isfinite(sequence.fps);
  const double fps = fps_known ? sequence.fps : options.fallback_fps;
  r.fps = fps;
  r.fps_assumed = !fps_known;

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = sequence.encoder.empty() ? "amrg" : "amrg (encoded by " + sequence.encoder + ")";
  model.scenes.emplace_back();
  model.defaultScene = 0;
  model.scenes[0].name = "amrg";
  model.scenes[0].extras = AmrgExtras({{"fps", tinygltf::Value(fps)},
                                       {"fps_assumed", tinygltf::Value(!fps_known)},
                                       {"frame_count", tinygltf::Value(static_cast<int>(sequence.frame_count))},
                                       {"segments", tinygltf::Value(static_cast<int>(sequence.segments.size()))}});
  BufferBuilder buffers(&model);

  bool any_uvs = false;
  for (const EncodedSegment& s : sequence.segments) any_uvs = any_uvs || s.base_mesh.mesh.has_uvs();
  // glTF texture of each amrg texture (0 = TEXR, k = extra_textures[k-1]), added when first used.
  std::map<uint32_t, int> gltf_texture;
  auto texture_index = [&](uint32_t index) -> StatusOr<int> {
    const EncodedTexture* source = SequenceTexture(sequence, index);
    if (!source || !any_uvs) return -1;
    if (auto it = gltf_texture.find(index); it != gltf_texture.end()) return it->second;
    bool transcoded = false;
    AMRG_ASSIGN_OR_RETURN(auto image, GltfImage(*source, options, &transcoded));
    r.texture_transcoded = r.texture_transcoded || transcoded;
    tinygltf::Image img;
    img.name = source->file_name;
    img.mimeType = image.second;
    img.bufferView = buffers.AddView(image.first.data(), image.first.size(), 0);
    model.images.push_back(img);
    if (model.samplers.empty()) {
      tinygltf::Sampler sampler;
      sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
      sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
      sampler.wrapS = sampler.wrapT = TINYGLTF_TEXTURE_WRAP_REPEAT;
      model.samplers.push_back(sampler);
    }
    tinygltf::Texture texture;
    texture.source = static_cast<int>(model.images.size() - 1);
    texture.sampler = 0;
    model.textures.push_back(texture);
    return gltf_texture[index] = static_cast<int>(model.textures.size() - 1);
  };
  auto add_material = [&](const std::string& name, uint32_t texture) -> Status {
    tinygltf::Material material;
    material.name = name;
    material.doubleSided = true;  // captured surfaces are often open
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    material.pbrMetallicRoughness.roughnessFactor = 1.0;
    if (texture != kInvalidIndex) {
      AMRG_ASSIGN_OR_RETURN(const int index, texture_index(texture));
      if (index >= 0) material.pbrMetallicRoughness.baseColorTexture.index = index;
    }
    model.materials.push_back(material);
    return Status::Ok();
  };
  if (sequence.materials.size() > 1) {
    for (const EncodedMaterial& m : sequence.materials) AMRG_RETURN_IF_ERROR(add_material(m.name, m.texture));
  } else {
    AMRG_RETURN_IF_ERROR(add_material("amrg", 0));
  }

  tinygltf::Animation animation;
  animation.name = "amrg";
  for (size_t s = 0; s < sequence.segments.size(); ++s)
    AMRG_RETURN_IF_ERROR(ExportSegment(sequence, s, fps, 0, options, &model, &buffers, &animation, &r));
  if (!animation.channels.empty()) model.animations.push_back(animation);
  r.segments = sequence.segments.size();
  // Local patches (PTCH) change their frame's triangles, which one glTF mesh
  // cannot do frame by frame: those frames are exported unpatched, and how
  // far that is from the decoded frames is measured (the patched frame
  // against the unpatched one, both directions).
  EvalOptions eval;
  eval.samples = 2000;
  eval.vertices_in_hausdorff = true;
  for (const EncodedSegment& s : sequence.segments) {
    if (!s.corrections || s.correction_frames.basis.size() != s.CorrectedMesh().positions.size()) continue;
    for (const FramePatch& patch : s.patches) {
      Frame unpatched = s.CorrectedMesh();
      AMRG_RETURN_IF_ERROR(ReconstructCorrected(s, s.correction_frames, patch.frame, unpatched.positions));
      Frame patched = unpatched;
      AMRG_RETURN_IF_ERROR(ApplyFramePatch(patch, patched));
      AMRG_ASSIGN_OR_RETURN(FrameError error, CompareFrames(patched, unpatched, eval));
      r.patched_frames += 1;
      r.patch_error_pct = std::max(r.patch_error_pct, error.hausdorff_pct);
    }
  }

  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/false, /*writeBinary=*/true))
    return Internal("glTF export: TinyGLTF could not write the model");
  std::string bytes = out.str();
  r.bytes = bytes.size();
  return bytes;
}

StatusOr<std::string> ExportGltfFromContainer(std::string_view amrg_bytes, const GltfOptions& options,
                                              GltfReport* report) {
  AMRG_ASSIGN_OR_RETURN(EncodedSequence sequence, ReadContainer(amrg_bytes));
  AMRG_RETURN_IF_ERROR(BindSegments(sequence));
  return ExportGltf(sequence, options, report);
}

}  // namespace amrg

// Base mesh coder: the BMSH chunk payload (docs/FORMAT.md §BMSH).
//
// A small amrg prefix (flags, quantisation, the canonical counts) followed by
// one Draco edgebreaker stream. Draco works on "points" (unique corner
// attribute combinations); amrg's Frame has per-vertex positions/colours and
// per-corner UVs, so the encoder maps each point to its (vertex, uv) pair with
// explicit attribute mappings, and the decoder maps back: one canonical
// vertex per Draco POSITION value, welded across UV seams because the seam's
// points share that value.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <utility>

#include <draco/compression/decode.h>
#include <draco/compression/expert_encode.h>
#include <draco/mesh/mesh.h>

#include "amrg/container.h"
#include "bitstream.h"
#include "codecs.h"
#include "draco_guard.h"

namespace amrg {
namespace {

using internal::ByteReader;
using internal::ByteWriter;

// BMSH flag bits. On-disk values: must not change.
constexpr uint8_t kBaseMeshHasUvs = 1u << 0;
constexpr uint8_t kBaseMeshHasColors = 1u << 1;
// Since 1.4: the payload after the prefix is amrg's own-layout stream
// (layout_mesh_codec.cpp), not Draco's; never with kBaseMeshHasUvs.
constexpr uint8_t kBaseMeshOwnLayout = 1u << 2;
// Since 1.5: the own-layout stream in its 1.5 coding (LayoutCoding::k15);
// only with kBaseMeshOwnLayout.
constexpr uint8_t kBaseMeshLayoutCoding15 = 1u << 3;
constexpr uint8_t kBaseMeshKnownFlags = kBaseMeshHasUvs | kBaseMeshHasColors | kBaseMeshOwnLayout | kBaseMeshLayoutCoding15;

bool FiniteFloat(double v) {
  return std::isfinite(v) && std::fabs(v) <= static_cast<double>(std::numeric_limits<float>::max());
}

Status ValidateSource(const Frame& mesh, const BaseMeshOptions& options) {
  if (options.position_bits < 1 || options.position_bits > 30) {
    return InvalidArgument("base mesh: position_bits must be in 1..30, got " +
                           std::to_string(options.position_bits));
  }
  if (options.uv_bits < 1 || options.uv_bits > 30) {
    return InvalidArgument("base mesh: uv_bits must be in 1..30, got " + std::to_string(options.uv_bits));
  }
  if (options.encoding_speed < 0 || options.encoding_speed > 5) {
    return InvalidArgument("base mesh: encoding_speed must be in 0..5 (6..10 tear UV seams), got " +
                           std::to_string(options.encoding_speed));
  }
  if (mesh.positions.size() > ContainerLimits::kMaxVertices) {
    return InvalidArgument("base mesh: " + std::to_string(mesh.positions.size()) +
                           " vertices exceed the limit " + std::to_string(ContainerLimits::kMaxVertices));
  }
  if (mesh.triangles.size() > ContainerLimits::kMaxTriangles) {
    return InvalidArgument("base mesh: " + std::to_string(mesh.triangles.size()) +
                           " triangles exceed the limit " + std::to_string(ContainerLimits::kMaxTriangles));
  }
  if (mesh.uvs.size() > ContainerLimits::kMaxUvs) {
    return InvalidArgument("base mesh: " + std::to_string(mesh.uvs.size()) + " UVs exceed the limit");
  }
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const Vec3& p = mesh.positions[i];
    if (!FiniteFloat(p.x()) || !FiniteFloat(p.y()) || !FiniteFloat(p.z())) {
      return InvalidArgument("base mesh: vertex " + std::to_string(i) + " is not finite (as float)");
    }
  }
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (uint32_t v : mesh.triangles[f]) {
      if (v >= mesh.positions.size()) {
        return InvalidArgument("base mesh: triangle " + std::to_string(f) + " references vertex " +
                               std::to_string(v) + " of " + std::to_string(mesh.positions.size()));
      }
    }
  }
  if (!mesh.uv_triangles.empty()) {
    if (mesh.uv_triangles.size() != mesh.triangles.size()) {
      return InvalidArgument("base mesh: " + std::to_string(mesh.uv_triangles.size()) +
                             " UV triangles for " + std::to_string(mesh.triangles.size()) + " triangles");
    }
    for (size_t f = 0; f < mesh.uv_triangles.size(); ++f) {
      for (uint32_t t : mesh.uv_triangles[f]) {
        if (t >= mesh.uvs.size()) {
          return InvalidArgument("base mesh: UV triangle " + std::to_string(f) + " references UV " +
                                 std::to_string(t) + " of " + std::to_string(mesh.uvs.size()));
        }
      }
    }
    for (size_t i = 0; i < mesh.uvs.size(); ++i) {
      if (!FiniteFloat(mesh.uvs[i].x()) || !FiniteFloat(mesh.uvs[i].y())) {
        return InvalidArgument("base mesh: UV " + std::to_string(i) + " is not finite (as float)");
      }
    }
  }
  if (!mesh.colors.empty() && mesh.colors.size() != mesh.positions.size()) {
    return InvalidArgument("base mesh: " + std::to_string(mesh.colors.size()) + " colours for " +
                           std::to_string(mesh.positions.size()) + " vertices");
  }
  return Status::Ok();
}

// One POSITION value per vertex, in vertex order (identity mapping until a
// caller sets an explicit one).
std::unique_ptr<draco::PointAttribute> PositionValues(const Frame& mesh) {
  auto position = std::make_unique<draco::PointAttribute>();
  position->Init(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32, false, mesh.positions.size());
  for (size_t v = 0; v < mesh.positions.size(); ++v) {
    const float p[3] = {static_cast<float>(mesh.positions[v].x()), static_cast<float>(mesh.positions[v].y()),
                        static_cast<float>(mesh.positions[v].z())};
    position->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(v)), p);
  }
  return position;
}

// One COLOR value per vertex, in vertex order.
std::unique_ptr<draco::PointAttribute> ColorValues(const Frame& mesh) {
  auto color = std::make_unique<draco::PointAttribute>();
  color->Init(draco::GeometryAttribute::COLOR, 3, draco::DT_UINT8, true, mesh.colors.size());
  for (size_t v = 0; v < mesh.colors.size(); ++v) {
    const uint8_t c[3] = {mesh.colors[v].r, mesh.colors[v].g, mesh.colors[v].b};
    color->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(v)), c);
  }
  return color;
}

// Draco stream of `mesh` (validated).
StatusOr<std::string> EncodeDraco(const Frame& mesh, const BaseMeshOptions& options, bool with_uvs,
                                  bool with_colors) {
  // Non-degenerate triangles only.
  std::vector<uint32_t> faces;
  faces.reserve(mesh.triangles.size());
  for (uint32_t f = 0; f < mesh.triangles.size(); ++f) {
    const Triangle& t = mesh.triangles[f];
    if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) faces.push_back(f);
  }
  if (faces.empty()) return InvalidArgument("base mesh: no non-degenerate triangle");

  // Points: distinct (vertex, uv) pairs, numbered in order of first corner.
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> point_of;
  std::vector<std::pair<uint32_t, uint32_t>> points;
  std::vector<std::array<uint32_t, 3>> face_points(faces.size());
  for (size_t i = 0; i < faces.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t v = mesh.triangles[faces[i]][c];
      const uint32_t uv = with_uvs ? mesh.uv_triangles[faces[i]][c] : 0;
      auto [it, inserted] = point_of.emplace(std::make_pair(v, uv), static_cast<uint32_t>(points.size()));
      if (inserted) points.emplace_back(v, uv);
      face_points[i][c] = it->second;
    }
  }

  draco::Mesh dm;
  dm.set_num_points(static_cast<uint32_t>(points.size()));
  for (const auto& fp : face_points) {
    dm.AddFace({draco::PointIndex(fp[0]), draco::PointIndex(fp[1]), draco::PointIndex(fp[2])});
  }

  auto position = PositionValues(mesh);
  position->SetExplicitMapping(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    position->SetPointMapEntry(draco::PointIndex(static_cast<uint32_t>(i)),
                               draco::AttributeValueIndex(points[i].first));
  }
  const int position_id = dm.AddAttribute(std::move(position));

  int uv_id = -1;
  if (with_uvs) {
    auto uv = std::make_unique<draco::PointAttribute>();
    uv->Init(draco::GeometryAttribute::TEX_COORD, 2, draco::DT_FLOAT32, false, mesh.uvs.size());
    for (size_t t = 0; t < mesh.uvs.size(); ++t) {
      const float q[2] = {static_cast<float>(mesh.uvs[t].x()), static_cast<float>(mesh.uvs[t].y())};
      uv->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(t)), q);
    }
    uv->SetExplicitMapping(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      uv->SetPointMapEntry(draco::PointIndex(static_cast<uint32_t>(i)),
                           draco::AttributeValueIndex(points[i].second));
    }
    uv_id = dm.AddAttribute(std::move(uv));
  }

  if (with_colors) {
    auto color = ColorValues(mesh);
    color->SetExplicitMapping(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      color->SetPointMapEntry(draco::PointIndex(static_cast<uint32_t>(i)),
                              draco::AttributeValueIndex(points[i].first));
    }
    dm.AddAttribute(std::move(color));
  }

  draco::ExpertEncoder encoder(dm);
  encoder.SetEncodingMethod(draco::MESH_EDGEBREAKER_ENCODING);
  encoder.SetSpeedOptions(options.encoding_speed, options.encoding_speed);
  encoder.SetAttributeQuantization(position_id, options.position_bits);
  if (uv_id >= 0) encoder.SetAttributeQuantization(uv_id, options.uv_bits);
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeToBuffer(&buffer);
  if (!status.ok()) return Internal(std::string("base mesh: Draco encoder failed: ") + status.error_msg());
  return std::string(buffer.data(), buffer.size());
}

struct Prefix {
  uint8_t flags = 0;
  uint8_t position_bits = 0;
  uint8_t uv_bits = 0;
  uint32_t vertex_count = 0;
  uint32_t triangle_count = 0;
  uint32_t uv_count = 0;
};

void WritePrefix(const Prefix& p, std::string* out) {
  ByteWriter w(out);
  w.PutU8(p.flags);
  w.PutU8(p.position_bits);
  w.PutU8(p.uv_bits);
  w.PutVarint(p.vertex_count);
  w.PutVarint(p.triangle_count);
  w.PutVarint(p.uv_count);
}

// Decodes a Draco stream (at payload offset `offset`) into the canonical
// Frame, checking it against `p` (whose counts the caller checked against
// its budget) before and while Draco runs.
StatusOr<Frame> DecodeDraco(std::string_view draco_bytes, uint64_t offset, const Prefix& p) {
  internal::DracoExpectation expect;
  expect.vertex_count = p.vertex_count;
  expect.triangle_count = p.triangle_count;
  expect.uvs = (p.flags & kBaseMeshHasUvs) != 0;
  expect.colors = (p.flags & kBaseMeshHasColors) != 0;
  AMRG_ASSIGN_OR_RETURN(internal::DracoStreamHeader header, internal::CheckDracoHeader(draco_bytes, offset, expect));
  AMRG_ASSIGN_OR_RETURN(std::unique_ptr<draco::Mesh> decoded,
                        internal::DecodeDracoBounded(draco_bytes, offset, header, expect));
  const draco::Mesh& dm = *decoded;

  const draco::PointAttribute* position = dm.GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (position == nullptr || position->data_type() != draco::DT_FLOAT32 || position->num_components() != 3) {
    return InvalidData("base mesh: Draco stream has no float32×3 POSITION attribute");
  }
  const draco::PointAttribute* uv = nullptr;
  if (p.flags & kBaseMeshHasUvs) {
    uv = dm.GetNamedAttribute(draco::GeometryAttribute::TEX_COORD);
    if (uv == nullptr || uv->data_type() != draco::DT_FLOAT32 || uv->num_components() != 2) {
      return InvalidData("base mesh: flags promise UVs but the Draco stream has no float32×2 TEX_COORD");
    }
  }
  const draco::PointAttribute* color = nullptr;
  if (p.flags & kBaseMeshHasColors) {
    color = dm.GetNamedAttribute(draco::GeometryAttribute::COLOR);
    if (color == nullptr || color->data_type() != draco::DT_UINT8 || color->num_components() != 3) {
      return InvalidData("base mesh: flags promise colours but the Draco stream has no uint8×3 COLOR");
    }
  }
  if (position->size() != p.vertex_count || dm.num_faces() != p.triangle_count ||
      (uv != nullptr && uv->size() != p.uv_count)) {
    return InvalidData("base mesh: Draco stream has " + std::to_string(position->size()) + " vertices, " +
                       std::to_string(dm.num_faces()) + " triangles, " +
                       std::to_string(uv ? uv->size() : 0) + " UVs; the header declares " +
                       std::to_string(p.vertex_count) + ", " + std::to_string(p.triangle_count) + ", " +
                       std::to_string(p.uv_count));
  }

  Frame frame;
  frame.positions.resize(p.vertex_count);
  for (uint32_t v = 0; v < p.vertex_count; ++v) {
    float q[3];
    position->GetValue(draco::AttributeValueIndex(v), q);
    if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2])) {
      return InvalidData("base mesh: vertex " + std::to_string(v) + " is not finite");
    }
    frame.positions[v] = Vec3(q[0], q[1], q[2]);
  }
  if (uv != nullptr) {
    frame.uvs.resize(p.uv_count);
    for (uint32_t t = 0; t < p.uv_count; ++t) {
      float q[2];
      uv->GetValue(draco::AttributeValueIndex(t), q);
      if (!std::isfinite(q[0]) || !std::isfinite(q[1])) {
        return InvalidData("base mesh: UV " + std::to_string(t) + " is not finite");
      }
      frame.uvs[t] = Vec2(q[0], q[1]);
    }
  }

  const uint32_t num_points = dm.num_points();
  auto mapped = [num_points](const draco::PointAttribute* att, draco::PointIndex point,
                             uint32_t* out) -> bool {
    if (point.value() >= num_points) return false;
    if (!att->is_mapping_identity() && point.value() >= att->indices_map_size()) return false;
    const draco::AttributeValueIndex value = att->mapped_index(point);
    if (value.value() >= att->size()) return false;
    *out = value.value();
    return true;
  };

  frame.triangles.resize(p.triangle_count);
  if (uv != nullptr) frame.uv_triangles.resize(p.triangle_count);
  // Colour of a vertex: that of its first point in face order.
  std::vector<uint8_t> color_set;
  if (color != nullptr) {
    frame.colors.assign(p.vertex_count, Rgb8{});
    color_set.assign(p.vertex_count, 0);
  }
  for (uint32_t f = 0; f < p.triangle_count; ++f) {
    const draco::Mesh::Face& face = dm.face(draco::FaceIndex(f));
    for (int c = 0; c < 3; ++c) {
      uint32_t v;
      if (!mapped(position, face[c], &v)) {
        return InvalidData("base mesh: triangle " + std::to_string(f) + " has an invalid position index");
      }
      frame.triangles[f][c] = v;
      if (uv != nullptr) {
        uint32_t t;
        if (!mapped(uv, face[c], &t)) {
          return InvalidData("base mesh: triangle " + std::to_string(f) + " has an invalid UV index");
        }
        frame.uv_triangles[f][c] = t;
      }
      if (color != nullptr && !color_set[v]) {
        uint32_t k;
        if (!mapped(color, face[c], &k)) {
          return InvalidData("base mesh: triangle " + std::to_string(f) + " has an invalid colour index");
        }
        uint8_t rgb[3];
        color->GetValue(draco::AttributeValueIndex(k), rgb);
        frame.colors[v] = Rgb8{rgb[0], rgb[1], rgb[2]};
        color_set[v] = 1;
      }
    }
  }
  return frame;
}

StatusOr<EncodedBaseMesh> EncodeAndDecode(const Frame& mesh, const BaseMeshOptions& options) {
  AMRG_RETURN_IF_ERROR(ValidateSource(mesh, options));
  const bool with_uvs = options.keep_uvs && mesh.has_uvs();
  const bool with_colors = options.keep_colors && mesh.has_colors();
  EncodedBaseMesh out;
  if (options.exact_layout) {
    // BMSH holds positions (and colours) in the mesh's order, CUVS the UVs.
    Prefix p;
    p.flags = static_cast<uint8_t>((with_colors ? kBaseMeshHasColors : 0) | kBaseMeshOwnLayout | kBaseMeshLayoutCoding15);
    p.position_bits = static_cast<uint8_t>(options.position_bits);
    p.vertex_count = static_cast<uint32_t>(mesh.positions.size());
    p.triangle_count = static_cast<uint32_t>(mesh.triangles.size());
    WritePrefix(p, &out.bytes);
    AMRG_ASSIGN_OR_RETURN(std::string stream, internal::EncodeLayoutMesh(mesh, options.position_bits, with_colors,
                                                                         internal::LayoutCoding::k15));
    AMRG_ASSIGN_OR_RETURN(out.mesh, internal::DecodeLayoutMesh(stream, p.vertex_count, p.triangle_count, with_colors,
                                                               internal::LayoutCoding::k15));
    out.bytes += stream;
    if (with_uvs) {
      AMRG_ASSIGN_OR_RETURN(out.corner_uvs, EncodeCornerUvs(mesh.uvs, mesh.uv_triangles, mesh.triangles, options.uv_bits));
      AMRG_RETURN_IF_ERROR(DecodeCornerUvs(out.corner_uvs, out.mesh.triangles, &out.mesh.uvs, &out.mesh.uv_triangles));
    }
    return out;
  }
  AMRG_ASSIGN_OR_RETURN(std::string draco_bytes, EncodeDraco(mesh, options, with_uvs, with_colors));

  // Decode our own stream to learn the canonical counts (Draco may split
  // non-manifold vertices and renumber everything).
  Prefix p;
  p.flags = static_cast<uint8_t>((with_uvs ? kBaseMeshHasUvs : 0) | (with_colors ? kBaseMeshHasColors : 0));
  p.position_bits = static_cast<uint8_t>(options.position_bits);
  p.uv_bits = static_cast<uint8_t>(with_uvs ? options.uv_bits : 0);
  {
    draco::DecoderBuffer buffer;
    buffer.Init(draco_bytes.data(), draco_bytes.size());
    draco::Decoder decoder;
    auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
    if (!decoded.ok()) return Internal("base mesh: Draco cannot decode its own stream");
    const draco::Mesh& dm = *decoded.value();
    p.vertex_count = static_cast<uint32_t>(dm.GetNamedAttribute(draco::GeometryAttribute::POSITION)->size());
    p.triangle_count = dm.num_faces();
    p.uv_count = with_uvs ? static_cast<uint32_t>(dm.GetNamedAttribute(draco::GeometryAttribute::TEX_COORD)->size()) : 0;
  }
  if (p.vertex_count > ContainerLimits::kMaxVertices || p.triangle_count > ContainerLimits::kMaxTriangles ||
      p.uv_count > ContainerLimits::kMaxUvs) {
    return InvalidArgument("base mesh: decoded counts exceed the limits");
  }
  WritePrefix(p, &out.bytes);
  AMRG_ASSIGN_OR_RETURN(out.mesh, DecodeDraco(draco_bytes, out.bytes.size(), p));
  out.bytes += draco_bytes;
  return out;
}

}  // namespace

StatusOr<std::string> EncodeBaseMesh(const Frame& mesh, const BaseMeshOptions& options) {
  if (options.exact_layout && options.keep_uvs && mesh.has_uvs())
    return InvalidArgument("base mesh: an exact-layout mesh with UVs needs its CUVS stream: use EncodeBaseMeshCanonical");
  AMRG_ASSIGN_OR_RETURN(EncodedBaseMesh result, EncodeAndDecode(mesh, options));
  return std::move(result.bytes);
}

StatusOr<EncodedBaseMesh> EncodeBaseMeshCanonical(const Frame& mesh, const BaseMeshOptions& options) {
  return EncodeAndDecode(mesh, options);
}

DecodeBudget DecodeBudget::FormatLimits() {
  DecodeBudget b;
  b.max_vertices = ContainerLimits::kMaxVertices;
  b.max_triangles = ContainerLimits::kMaxTriangles;
  b.max_frames = ContainerLimits::kMaxFrames;
  b.max_memory_bytes = std::numeric_limits<uint64_t>::max();
  return b;
}

uint64_t EstimateBaseMeshDecodeBytes(uint64_t vertices, uint64_t triangles, uint64_t uvs) {
  // Measured peaks of DecodeBaseMesh (docs/HOSTILE_INPUT.md "Decode budget"),
  // rounded up: Draco's corner tables, attribute buffers and point maps,
  // then the Frame.
  constexpr uint64_t kPerVertex = 64, kPerTriangle = 160, kPerUv = 32;
  return kPerVertex * vertices + kPerTriangle * triangles + kPerUv * uvs;
}

StatusOr<Frame> DecodeBaseMesh(std::string_view bytes, const DecodeBudget& budget) {
  ByteReader r(bytes);
  Prefix p;
  AMRG_RETURN_IF_ERROR(r.ReadU8(&p.flags));
  if (p.flags & ~kBaseMeshKnownFlags) return InvalidData("base mesh: unknown flag bits " + std::to_string(p.flags));
  AMRG_RETURN_IF_ERROR(r.ReadU8(&p.position_bits));
  AMRG_RETURN_IF_ERROR(r.ReadU8(&p.uv_bits));
  if (p.position_bits < 1 || p.position_bits > 30) return InvalidData("base mesh: position_bits out of 1..30");
  if ((p.flags & kBaseMeshHasUvs) ? (p.uv_bits < 1 || p.uv_bits > 30) : p.uv_bits != 0) {
    return InvalidData("base mesh: uv_bits inconsistent with the UV flag");
  }
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxVertices, "vertex count", &p.vertex_count));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxTriangles, "triangle count", &p.triangle_count));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxUvs, "UV count", &p.uv_count));
  if (!(p.flags & kBaseMeshHasUvs) && p.uv_count != 0) return InvalidData("base mesh: UV count without UVs");
  if (p.triangle_count == 0) return InvalidData("base mesh: no triangles");
  if ((p.flags & kBaseMeshLayoutCoding15) && !(p.flags & kBaseMeshOwnLayout))
    return InvalidData("base mesh: the 1.5 layout coding flag without the own-layout flag");
  if (p.flags & kBaseMeshOwnLayout) {
    if (p.flags & kBaseMeshHasUvs) return InvalidData("base mesh: an own-layout mesh keeps its UVs in CUVS, not BMSH");
    AMRG_RETURN_IF_ERROR(internal::CheckBaseMeshBudget(
        p.vertex_count, p.triangle_count, internal::EstimateLayoutMeshDecodeBytes(p.vertex_count, p.triangle_count),
        budget));
    return internal::DecodeLayoutMesh(r.rest(), p.vertex_count, p.triangle_count, (p.flags & kBaseMeshHasColors) != 0,
                                      (p.flags & kBaseMeshLayoutCoding15) ? internal::LayoutCoding::k15
                                                                          : internal::LayoutCoding::k14);
  }
  AMRG_RETURN_IF_ERROR(internal::CheckBaseMeshBudget(p.vertex_count, p.triangle_count,
                                                     EstimateBaseMeshDecodeBytes(p.vertex_count, p.triangle_count, p.uv_count),
                                                     budget));
  return DecodeDraco(r.rest(), r.position(), p);
}

StatusOr<size_t> EstimateBaseMeshColorBytes(std::string_view bytes) {
  ByteReader r(bytes);
  uint8_t flags = 0, position_bits = 0, uv_bits = 0;
  AMRG_RETURN_IF_ERROR(r.ReadU8(&flags));
  AMRG_RETURN_IF_ERROR(r.ReadU8(&position_bits));
  AMRG_RETURN_IF_ERROR(r.ReadU8(&uv_bits));
  if (!(flags & kBaseMeshHasColors)) return size_t{0};
  AMRG_ASSIGN_OR_RETURN(Frame mesh, DecodeBaseMesh(bytes));
  BaseMeshOptions options;
  options.position_bits = position_bits;
  if (uv_bits > 0) options.uv_bits = uv_bits;
  AMRG_ASSIGN_OR_RETURN(std::string with, EncodeBaseMesh(mesh, options));
  options.keep_colors = false;
  AMRG_ASSIGN_OR_RETURN(std::string without, EncodeBaseMesh(mesh, options));
  return with.size() > without.size() ? with.size() - without.size() : size_t{0};
}

}  // namespace amrg

namespace amrg::internal {

StatusOr<uint32_t> BaseMeshVertexCount(std::string_view bytes) {
  ByteReader r(bytes);
  uint8_t skip;
  for (int i = 0; i < 3; ++i) AMRG_RETURN_IF_ERROR(r.ReadU8(&skip));
  uint32_t count;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxVertices, "vertex count", &count));
  return count;
}

}  // namespace amrg::internal

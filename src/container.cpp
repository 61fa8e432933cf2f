// The .amrg container (docs/FORMAT.md): file header, chunk framing with
// CRC-32, the sequence/segment chunk grammar, and the cross-chunk checks.
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cerrno>
#include <cstring>
#include <functional>
#include <utility>

#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/subdivision.h"
#include "amrg/frame_patch.h"
#include "amrg/version.h"
#include "bitstream.h"
#include "codecs.h"
#include "container_parser.h"

namespace amrg {
namespace {

using internal::ByteReader;
using internal::ByteWriter;
using internal::CheckFileHeader;
using internal::DecodeSegmentHeader;
using internal::ContainerParser;
using internal::kChunkOverhead;
using internal::kFileHeaderBytes;
using internal::NextChunk;
using internal::RawChunk;

constexpr char kMagic[8] = {'\x89', 'A', 'M', 'R', 'G', '\r', '\n', '\x1a'};

constexpr uint32_t FourCc(const char (&s)[5]) {
  return static_cast<uint32_t>(static_cast<uint8_t>(s[0])) |
         static_cast<uint32_t>(static_cast<uint8_t>(s[1])) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(s[2])) << 16 |
         static_cast<uint32_t>(static_cast<uint8_t>(s[3])) << 24;
}

// Chunk types: the four ASCII bytes as a little-endian u32.
// On-disk values: must not change; new types are appended.
enum ChunkType : uint32_t {
  kChunkHead = FourCc("HEAD"),     // sequence header (first chunk)
  kChunkTexture = FourCc("TEXR"),  // texture image (optional, before the first SEGM)
  kChunkSegment = FourCc("SEGM"),  // starts a segment
  kChunkBaseMesh = FourCc("BMSH"), // segment: base mesh (Draco)
  kChunkGraph = FourCc("GRPH"),    // segment: graph description
  kChunkSkin = FourCc("SKIN"),     // segment: skin binding (optional)
  kChunkTracks = FourCc("TRCK"),   // segment: node tracks
  kChunkCornerUvs = FourCc("CUVS"),  // segment: UVs of an exact-layout base mesh (optional; since 1.1)
  kChunkSkinParameters = FourCc("SKNP"),  // segment: how to derive the skin binding (optional; since 1.1)
  kChunkMaterials = FourCc("MATL"),      // materials of a multi-material sequence (optional; since 1.2)
  kChunkExtraTexture = FourCc("TEXA"),   // a texture after the first (optional, repeated; since 1.2)
  kChunkFaceMaterials = FourCc("FMAT"),  // segment: per-triangle material indices (optional; since 1.2)
  kChunkCorrections = FourCc("CORR"),  // segment: per-vertex corrections (optional; since 1.2)
  kChunkAdaptiveCorrections = FourCc("CORA"),  // segment: the same, models carried over frames (optional; since 1.5)
  kChunkSubdividedCorrections = FourCc("CORS"),  // segment: CORA's on the subdivided base mesh (optional; since 1.6)
  kChunkWeldedCorrections = FourCc("CORW"),  // segment: CORS's at levels 0..2, copies welded (optional; since 1.7)
  kChunkPatches = FourCc("PTCH"),  // segment: local patches of corrected frames (optional; since 1.8)
  kChunkCodedPatches = FourCc("PTCA"),  // segment: PTCH's, the removed triangles range coded (optional; since 1.9)
  kChunkFrameIndex = FourCc("FIDX"),   // where each segment starts (optional, before END; since 1.3)
  kChunkEnd = FourCc("END "),      // last chunk, empty
};

// HEAD flag bits. On-disk values: must not change.
constexpr uint8_t kHeadHasFrameNames = 1u << 0;
constexpr uint8_t kHeadKnownFlags = kHeadHasFrameNames;

constexpr double kMaxFps = 1e6;

bool IsKnownType(uint32_t t) {
  switch (t) {
    case kChunkHead: case kChunkTexture: case kChunkSegment: case kChunkBaseMesh:
    case kChunkGraph: case kChunkSkin: case kChunkTracks: case kChunkCornerUvs:
    case kChunkSkinParameters: case kChunkMaterials: case kChunkExtraTexture: case kChunkFaceMaterials:
    case kChunkCorrections: case kChunkAdaptiveCorrections: case kChunkSubdividedCorrections:
    case kChunkWeldedCorrections: case kChunkPatches: case kChunkCodedPatches: case kChunkFrameIndex:
    case kChunkEnd:
      return true;
    default:
      return false;
  }
}

uint32_t TypeOf(std::string_view four) {
  uint32_t t = 0;
  for (int i = 0; i < 4; ++i) t |= static_cast<uint32_t>(static_cast<uint8_t>(four[i])) << (8 * i);
  return t;
}

std::string PrintableType(std::string_view four) {
  std::string s;
  for (char c : four) s.push_back(c >= 0x20 && c <= 0x7E ? c : '?');
  return s;
}

// A segment without a SKIN chunk is bound at decode from vertex_node: it
// needs at least one vertex with a node.
bool AnyVertexHasANode(const GraphDescription& graph) {
  const uint32_t nodes = static_cast<uint32_t>(graph.nodes.size());
  return std::any_of(graph.vertex_node.begin(), graph.vertex_node.end(), [&](uint32_t n) { return n < nodes; });
}

bool PrintableAscii(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return c >= 0x20 && c <= 0x7E; });
}

// A material name an MTL can hold on its newmtl line: 1..255 bytes, no
// control characters (UTF-8 is fine).
bool ValidMaterialName(std::string_view s) {
  return !s.empty() && s.size() <= ContainerLimits::kMaxNameBytes &&
         std::none_of(s.begin(), s.end(), [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7F; });
}

// A file name the decoder may create inside its output directory.
bool ValidFileName(std::string_view s) {
  if (s.empty() || s.size() > ContainerLimits::kMaxNameBytes || s == "." || s == "..") return false;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7F || c == '/' || c == '\\' || c == ':') return false;
  }
  return true;
}

uint32_t Crc(std::string_view type, std::string_view payload) {
  uLong crc = crc32_z(0L, Z_NULL, 0);
  crc = crc32_z(crc, reinterpret_cast<const Bytef*>(type.data()), type.size());
  // (zlib treats a null buffer as "return the initial value": skip empty payloads.)
  if (!payload.empty()) crc = crc32_z(crc, reinterpret_cast<const Bytef*>(payload.data()), payload.size());
  return static_cast<uint32_t>(crc);
}

// ---------------------------------------------------------------------------
// Framing
// ---------------------------------------------------------------------------

std::string ChunkWhere(const RawChunk& c) {
  const std::string ordinal = c.index == internal::kUnknownChunkIndex ? "" : " #" + std::to_string(c.index);
  return "chunk " + PrintableType(c.type) + ordinal + " at offset " + std::to_string(c.offset);
}

Status ChunkError(const RawChunk& c, const Status& s) {
  return Status(s.code(), ChunkWhere(c) + ": " + s.message());
}

Status ChunkError(const RawChunk& c, const std::string& message) {
  return InvalidData(ChunkWhere(c) + ": " + message);
}

}  // namespace

namespace internal {

Status CheckFileHeader(std::string_view bytes, ContainerHeader* header) {
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    if (bytes.size() < sizeof kMagic && std::memcmp(bytes.data(), kMagic, bytes.size()) == 0) {
      return InvalidData("truncated: file of " + std::to_string(bytes.size()) + " bytes ends inside the magic");
    }
    return InvalidData("not an .amrg file: bad magic at offset 0");
  }
  if (bytes.size() < kFileHeaderBytes) {
    return InvalidData("truncated: file of " + std::to_string(bytes.size()) + " bytes ends inside the header");
  }
  header->format_major = static_cast<uint8_t>(bytes[8]);
  header->format_minor = static_cast<uint8_t>(bytes[9]);
  if (header->format_major != kFormatMajor) {
    return Unsupported("unsupported .amrg format version " + std::to_string(header->format_major) + "." +
                       std::to_string(header->format_minor) + " (this reader reads " +
                       std::to_string(kFormatMajor) + ".x)");
  }
  if (bytes[10] != 0 || bytes[11] != 0) return InvalidData("header: reserved bytes at offset 10 are not zero");
  return Status::Ok();
}

Status ChunkHeader(std::string_view eight, uint64_t offset, std::string* type, uint32_t* length) {
  if (eight.size() < 8) {
    return InvalidData("truncated: chunk at offset " + std::to_string(offset) + ": chunk header needs 8 bytes, " +
                       std::to_string(eight.size()) + " left");
  }
  type->assign(eight.substr(0, 4));
  ByteReader r(eight.substr(4, 4), offset + 4);
  AMRG_RETURN_IF_ERROR(r.ReadU32(length));
  if (*length > ContainerLimits::kMaxChunkBytes)
    return InvalidData("chunk " + PrintableType(*type) + " at offset " + std::to_string(offset) + ": length " +
                       std::to_string(*length) + " over the limit");
  return Status::Ok();
}

bool IsChunkType(const RawChunk& c, const char (&four)[5]) { return TypeOf(c.type) == FourCc(four); }

Status NextChunk(std::string_view bytes, size_t pos, uint64_t base, uint32_t index, RawChunk* c) {
  c->offset = base + pos;
  c->index = index;
  const size_t left = bytes.size() - pos;
  const std::string where = (index == kUnknownChunkIndex ? "chunk" : "chunk #" + std::to_string(index)) +
                            " at offset " + std::to_string(base + pos);
  if (left < 8) {
    return InvalidData("truncated: " + where + ": chunk header needs 8 bytes, " + std::to_string(left) + " left");
  }
  c->type = bytes.substr(pos, 4);
  ByteReader r(bytes.substr(pos + 4, 4), base + pos + 4);
  uint32_t length;
  AMRG_RETURN_IF_ERROR(r.ReadU32(&length));
  if (length > ContainerLimits::kMaxChunkBytes || uint64_t{length} + kChunkOverhead > left) {
    return InvalidData("truncated: " + ChunkWhere(*c) + ": length " + std::to_string(length) +
                       " runs past the end of the file (" + std::to_string(left - std::min<size_t>(left, 12)) +
                       " payload bytes left)");
  }
  c->payload = bytes.substr(pos + 8, length);
  ByteReader crc_reader(bytes.substr(pos + 8 + length, 4), base + pos + 8 + length);
  AMRG_RETURN_IF_ERROR(crc_reader.ReadU32(&c->stored_crc));
  c->computed_crc = Crc(c->type, c->payload);
  return Status::Ok();
}

}  // namespace internal

namespace {

void PutChunk(std::string* out, uint32_t type, std::string_view payload) {
  ByteWriter w(out);
  char four[4];
  for (int i = 0; i < 4; ++i) four[i] = static_cast<char>((type >> (8 * i)) & 0xFF);
  w.PutBytes(std::string_view(four, 4));
  w.PutU32(static_cast<uint32_t>(payload.size()));
  w.PutBytes(payload);
  w.PutU32(Crc(std::string_view(four, 4), payload));
}

// ---------------------------------------------------------------------------
// Writer validation
// ---------------------------------------------------------------------------

Status ValidateExtra(const std::vector<ExtraChunk>& extras, const std::string& where) {
  if (extras.size() > ContainerLimits::kMaxExtraChunks) {
    return InvalidArgument(where + ": more than 1024 extra chunks");
  }
  for (size_t i = 0; i < extras.size(); ++i) {
    const ExtraChunk& e = extras[i];
    const std::string w = where + ".extra_chunks[" + std::to_string(i) + "]: ";
    if (e.type.size() != 4 || !PrintableAscii(e.type)) return InvalidArgument(w + "type must be 4 printable ASCII bytes");
    if (IsKnownType(TypeOf(e.type))) return InvalidArgument(w + "type " + e.type + " is a known chunk type");
    if (e.payload.size() > ContainerLimits::kMaxChunkBytes) return InvalidArgument(w + "payload too large");
  }
  return Status::Ok();
}

Status ValidateTexture(const EncodedTexture& t, const std::string& where) {
  if (!ValidFileName(t.file_name)) return InvalidArgument(where + ".file_name is not a valid file name");
  if (t.media_type.size() > ContainerLimits::kMaxTextBytes || !PrintableAscii(t.media_type)) {
    return InvalidArgument(where + ".media_type must be printable ASCII, at most 255 bytes");
  }
  if (t.bytes.size() > ContainerLimits::kMaxTextureBytes) return InvalidArgument(where + " larger than 1 GiB");
  return Status::Ok();
}

Status ValidateMaterials(const EncodedSequence& s) {
  if (s.materials.empty()) {
    if (!s.extra_textures.empty()) return InvalidArgument("extra_textures without materials");
    return Status::Ok();
  }
  if (s.materials.size() < 2 || s.materials.size() > ContainerLimits::kMaxMaterials)
    return InvalidArgument(std::to_string(s.materials.size()) + " materials (2..1024, or none)");
  if (!s.extra_textures.empty() && !s.texture) return InvalidArgument("extra_textures without a first texture");
  if (s.extra_textures.size() >= ContainerLimits::kMaxMaterials) return InvalidArgument("too many extra_textures");
  const size_t textures = (s.texture ? 1 : 0) + s.extra_textures.size();
  for (size_t i = 0; i < s.materials.size(); ++i) {
    const EncodedMaterial& m = s.materials[i];
    const std::string w = "materials[" + std::to_string(i) + "]";
    if (!ValidMaterialName(m.name)) return InvalidArgument(w + ".name must be 1..255 bytes without control characters");
    if (m.texture != kInvalidIndex && m.texture >= textures)
      return InvalidArgument(w + ".texture " + std::to_string(m.texture) + " of " + std::to_string(textures) + " textures");
  }
  for (size_t i = 0; i < s.extra_textures.size(); ++i)
    AMRG_RETURN_IF_ERROR(ValidateTexture(s.extra_textures[i], "extra_textures[" + std::to_string(i) + "]"));
  return Status::Ok();
}

// Everything of `s` but its segments, for a file of `segment_count` segments.
Status ValidateHeader(const EncodedSequence& s, size_t segment_count) {
  if (s.frame_count > ContainerLimits::kMaxFrames) {
    return InvalidArgument("frame_count " + std::to_string(s.frame_count) + " exceeds the limit " +
                           std::to_string(ContainerLimits::kMaxFrames));
  }
  if (!(std::isfinite(s.fps) && s.fps >= 0 && s.fps <= kMaxFps)) return InvalidArgument("fps must be in [0, 1e6]");
  if (s.encoder.size() > ContainerLimits::kMaxTextBytes) return InvalidArgument("encoder string longer than 255 bytes");
  if (!s.frame_names.empty()) {
    if (s.frame_names.size() != s.frame_count) {
      return InvalidArgument(std::to_string(s.frame_names.size()) + " frame names for " +
                             std::to_string(s.frame_count) + " frames");
    }
    for (size_t i = 0; i < s.frame_names.size(); ++i) {
      if (!ValidFileName(s.frame_names[i])) {
        return InvalidArgument("frame_names[" + std::to_string(i) + "] is not a valid file name (1..255 bytes, "
                               "no '/', '\\\\', ':' or control characters, not . or ..)");
      }
    }
  }
  if (s.texture) AMRG_RETURN_IF_ERROR(ValidateTexture(*s.texture, "texture"));
  AMRG_RETURN_IF_ERROR(ValidateMaterials(s));
  AMRG_RETURN_IF_ERROR(ValidateExtra(s.extra_chunks, "sequence"));
  if (segment_count > ContainerLimits::kMaxSegments) return InvalidArgument("too many segments");
  if (s.frame_count > 0 && segment_count == 0) return InvalidArgument("frames but no segment");
  return Status::Ok();
}

// Segment `i` of a sequence (with MATL when `has_materials`) that must start
// at frame `first_frame`.
Status ValidateSegment(const EncodedSegment& g, size_t i, uint64_t first_frame, bool has_materials) {
  const std::string w = "segments[" + std::to_string(i) + "]";
  if (g.first_frame != first_frame) {
    return InvalidArgument(w + ".first_frame is " + std::to_string(g.first_frame) + ", expected " +
                           std::to_string(first_frame) + " (segments cover the frames in order)");
  }
  if (g.frame_count == 0) return InvalidArgument(w + ".frame_count is 0");
  if (g.base_mesh.bytes.empty()) {
    return InvalidArgument(w + ".base_mesh.bytes is empty: encode it with EncodeBaseMeshCanonical");
  }
  auto vertices = internal::BaseMeshVertexCount(g.base_mesh.bytes);
  if (!vertices.ok()) return InvalidArgument(w + ".base_mesh.bytes: " + vertices.status().message());
  if (g.tracks.frame_count != g.frame_count) {
    return InvalidArgument(w + ".tracks.frame_count " + std::to_string(g.tracks.frame_count) +
                           " differs from the segment's " + std::to_string(g.frame_count));
  }
  if (g.tracks.node_count != g.graph.nodes.size()) {
    return InvalidArgument(w + ".tracks.node_count " + std::to_string(g.tracks.node_count) + " differs from " +
                           std::to_string(g.graph.nodes.size()) + " graph nodes");
  }
  if (!g.binding.vertices.empty() && g.binding.vertices.size() != *vertices) {
    return InvalidArgument(w + ".binding has " + std::to_string(g.binding.vertices.size()) +
                           " vertices, the base mesh " + std::to_string(*vertices));
  }
  if (!g.graph.vertex_node.empty() && g.graph.vertex_node.size() != *vertices) {
    return InvalidArgument(w + ".graph.vertex_node has " + std::to_string(g.graph.vertex_node.size()) +
                           " entries, the base mesh " + std::to_string(*vertices) + " vertices");
  }
  if (!g.base_mesh.face_materials.empty() && !has_materials)
    return InvalidArgument(w + ".base_mesh.face_materials in a sequence without materials");
  if (g.skin_parameters && !g.binding.vertices.empty())
    return InvalidArgument(w + " has skin_parameters and a stored binding: the parameters only say how to derive one");
  if (g.subdivision_levels > kMaxSubdivisionLevels || (g.subdivision_levels > 0 && !g.corrections))
    return InvalidArgument(w + ".subdivision_levels " + std::to_string(g.subdivision_levels) +
                           (g.corrections ? " (at most " + std::to_string(kMaxSubdivisionLevels) + ")"
                                          : " without corrections"));
  if (g.subdivision_levels > 0 && g.corrections->coding != CorrectionCoding::kAdaptive)
    return InvalidArgument(w + ": subdivided corrections are coded as CORA's (CORS), not per frame");
  if (g.welded_corrections && (!g.corrections || g.corrections->coding != CorrectionCoding::kAdaptive))
    return InvalidArgument(w + ": welded corrections (CORW) need corrections coded as CORA's");
  size_t corrected_vertices = *vertices;
  if (g.subdivision_levels > 0) {
    auto fine = SubdivideTriangles(g.base_mesh.mesh.triangles, *vertices, g.subdivision_levels, &corrected_vertices);
    if (!fine.ok()) return InvalidArgument(w + ".base_mesh: " + fine.status().message());
  }
  if (g.corrections &&
      (g.corrections->vertex_count != corrected_vertices || g.corrections->frame_count != g.frame_count))
    return InvalidArgument(w + ".corrections are for " + std::to_string(g.corrections->vertex_count) +
                           " vertices x " + std::to_string(g.corrections->frame_count) + " frames, the segment has " +
                           std::to_string(corrected_vertices) + " x " + std::to_string(g.frame_count));
  if (!g.patches.empty()) {
    if (!g.corrections) return InvalidArgument(w + ".patches without corrections: they patch corrected frames");
    const Frame& base = g.base_mesh.mesh;
    const uint64_t corrected_triangles = uint64_t{base.triangles.size()} << (2 * g.subdivision_levels);
    for (size_t k = 0; k < g.patches.size(); ++k) {
      const FramePatch& p = g.patches[k];
      const std::string pw = w + ".patches[" + std::to_string(k) + "]";
      if (p.frame >= g.frame_count || (k > 0 && p.frame <= g.patches[k - 1].frame))
        return InvalidArgument(pw + ".frame " + std::to_string(p.frame) + ": past the segment or not ascending");
      for (size_t r = 0; r < p.removed.size(); ++r)
        if (p.removed[r] >= corrected_triangles || (r > 0 && p.removed[r] <= p.removed[r - 1]))
          return InvalidArgument(pw + ".removed: not ascending below the corrected mesh's " +
                                 std::to_string(corrected_triangles) + " triangles");
      if (p.mesh.bytes.empty() != p.mesh.mesh.triangles.empty() || (p.mesh.bytes.empty() && p.removed.empty()))
        return InvalidArgument(pw + ": neither removes nor adds, or its mesh has no bytes");
      if (!p.mesh.bytes.empty() &&
          (p.mesh.mesh.has_uvs() != base.has_uvs() || p.mesh.mesh.has_colors() != base.has_colors()))
        return InvalidArgument(pw + ".mesh: its UVs or colours are not the base mesh's");
      if (!p.mesh.face_materials.empty() && !has_materials)
        return InvalidArgument(pw + ".mesh.face_materials in a sequence without materials");
    }
  }
  if (g.binding.vertices.empty() && !AnyVertexHasANode(g.graph)) {
    return InvalidArgument(w + " stores no binding and no vertex with a node (graph.vertex_node): "
                               "no decoder could derive its skin");
  }
  return ValidateExtra(g.extra_chunks, w);
}

Status ValidateSequence(const EncodedSequence& s) {
  AMRG_RETURN_IF_ERROR(ValidateHeader(s, s.segments.size()));
  uint64_t next = 0;
  for (size_t i = 0; i < s.segments.size(); ++i) {
    AMRG_RETURN_IF_ERROR(ValidateSegment(s.segments[i], i, next, !s.materials.empty()));
    next += s.segments[i].frame_count;
    if (next > s.frame_count) return InvalidArgument("segments[" + std::to_string(i) + "] runs past frame_count");
  }
  if (next != s.frame_count) {
    return InvalidArgument("segments cover " + std::to_string(next) + " of " + std::to_string(s.frame_count) + " frames");
  }
  return Status::Ok();
}

std::string EncodeHead(const EncodedSequence& s, size_t segment_count) {
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(s.frame_count);
  w.PutVarint(segment_count);
  w.PutF64(s.fps);
  w.PutVarint(s.source_bytes);
  w.PutString(s.encoder);
  w.PutU8(s.frame_names.empty() ? 0 : kHeadHasFrameNames);
  // Front coding: bytes shared with the previous name, then the rest.
  std::string_view prev;
  for (const std::string& name : s.frame_names) {
    size_t shared = 0;
    while (shared < prev.size() && shared < name.size() && prev[shared] == name[shared]) ++shared;
    w.PutVarint(shared);
    w.PutString(std::string_view(name).substr(shared));
    prev = name;
  }
  return out;
}

std::string EncodeTexture(const EncodedTexture& t) {
  std::string out;
  ByteWriter w(&out);
  w.PutString(t.file_name);
  w.PutString(t.media_type);
  w.PutBytes(t.bytes);
  return out;
}

std::string EncodeMaterials(const std::vector<EncodedMaterial>& materials) {
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(materials.size());
  for (const EncodedMaterial& m : materials) {
    w.PutString(m.name);
    w.PutVarint(m.texture == kInvalidIndex ? 0 : uint64_t{m.texture} + 1);
  }
  return out;
}

std::string EncodeSegmentHeader(uint32_t index, uint32_t first_frame, uint32_t frame_count) {
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(index);
  w.PutVarint(first_frame);
  w.PutVarint(frame_count);
  return out;
}

}  // namespace

namespace internal {

// A SEGM payload; `offset` is its file offset (for messages).
Status DecodeSegmentHeader(std::string_view payload, uint64_t offset, uint32_t* index, uint32_t* first,
                           uint32_t* count) {
  ByteReader r(payload, offset);
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxSegments, "segment index", index));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxFrames, "first frame", first));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxFrames, "frame count", count));
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s)");
  return Status::Ok();
}

}  // namespace internal

namespace {

// The bytes of a file up to its first segment: magic, version, HEAD (for
// `segment_count` segments), TEXR, TEXA, MATL, the sequence's extra chunks.
std::string HeadBytes(const EncodedSequence& sequence, size_t segment_count) {
  std::string out(kMagic, sizeof kMagic);
  out.push_back(static_cast<char>(kFormatMajor));
  out.push_back(static_cast<char>(kFormatMinor));
  out.push_back(0);
  out.push_back(0);
  PutChunk(&out, kChunkHead, EncodeHead(sequence, segment_count));
  if (sequence.texture) PutChunk(&out, kChunkTexture, EncodeTexture(*sequence.texture));
  for (const EncodedTexture& t : sequence.extra_textures) PutChunk(&out, kChunkExtraTexture, EncodeTexture(t));
  if (!sequence.materials.empty()) PutChunk(&out, kChunkMaterials, EncodeMaterials(sequence.materials));
  for (const ExtraChunk& e : sequence.extra_chunks) PutChunk(&out, TypeOf(e.type), e.payload);
  return out;
}

// ---------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------

struct HeadInfo {
  uint32_t segment_count = 0;
};

Status DecodeHead(const RawChunk& c, EncodedSequence* s, HeadInfo* info) {
  ByteReader r(c.payload, c.offset + 8);
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxFrames, "frame count", &s->frame_count));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxSegments, "segment count", &info->segment_count));
  if (info->segment_count > s->frame_count) return r.Invalid("more segments than frames");
  if (s->frame_count > 0 && info->segment_count == 0) return r.Invalid("frames but no segment");
  AMRG_RETURN_IF_ERROR(r.ReadF64(&s->fps));
  if (!(std::isfinite(s->fps) && s->fps >= 0 && s->fps <= kMaxFps)) return r.Invalid("fps out of [0, 1e6]");
  AMRG_RETURN_IF_ERROR(r.ReadVarint(&s->source_bytes));
  AMRG_RETURN_IF_ERROR(r.ReadString(ContainerLimits::kMaxTextBytes, "encoder string length", &s->encoder));
  uint8_t flags;
  AMRG_RETURN_IF_ERROR(r.ReadU8(&flags));
  if (flags & ~kHeadKnownFlags) return r.Invalid("unknown flag bits " + std::to_string(flags));
  if (flags & kHeadHasFrameNames) {
    // Each name takes at least 2 bytes: no allocation beyond the payload.
    if (uint64_t{s->frame_count} * 2 > r.remaining()) {
      return r.Truncated("frame names", uint64_t{s->frame_count} * 2);
    }
    s->frame_names.resize(s->frame_count);
    std::string prev;
    for (uint32_t i = 0; i < s->frame_count; ++i) {
      uint64_t shared;
      AMRG_RETURN_IF_ERROR(r.ReadVarintMax(prev.size(), "shared name prefix", &shared));
      std::string suffix;
      AMRG_RETURN_IF_ERROR(r.ReadString(ContainerLimits::kMaxNameBytes, "name length", &suffix));
      std::string name = prev.substr(0, static_cast<size_t>(shared)) + suffix;
      if (!ValidFileName(name)) return r.Invalid("frame name " + std::to_string(i) + " is not a valid file name");
      s->frame_names[i] = name;
      prev = std::move(name);
    }
  }
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s)");
  return Status::Ok();
}

Status DecodeTexture(const RawChunk& c, EncodedTexture* t) {
  ByteReader r(c.payload, c.offset + 8);
  AMRG_RETURN_IF_ERROR(r.ReadString(ContainerLimits::kMaxNameBytes, "file name length", &t->file_name));
  if (!ValidFileName(t->file_name)) return r.Invalid("texture file name is not a valid file name");
  AMRG_RETURN_IF_ERROR(r.ReadString(ContainerLimits::kMaxTextBytes, "media type length", &t->media_type));
  if (!PrintableAscii(t->media_type)) return r.Invalid("media type is not printable ASCII");
  if (r.remaining() > ContainerLimits::kMaxTextureBytes) return r.Invalid("texture larger than 1 GiB");
  t->bytes.assign(r.rest().data(), r.remaining());
  return Status::Ok();
}

Status DecodeMaterials(const RawChunk& c, std::vector<EncodedMaterial>* materials) {
  ByteReader r(c.payload, c.offset + 8);
  uint32_t count = 0;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxMaterials, "material count", &count));
  if (count < 2) return r.Invalid("material count " + std::to_string(count) + " (a MATL chunk lists 2 or more)");
  if (uint64_t{count} * 3 > r.remaining()) return r.Truncated("materials", uint64_t{count} * 3);
  materials->resize(count);
  for (EncodedMaterial& m : *materials) {
    AMRG_RETURN_IF_ERROR(r.ReadString(ContainerLimits::kMaxNameBytes, "material name length", &m.name));
    if (!ValidMaterialName(m.name)) return r.Invalid("material name is empty or has control characters");
    uint32_t texture = 0;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxMaterials, "material texture", &texture));
    m.texture = texture == 0 ? kInvalidIndex : texture - 1;
  }
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s)");
  return Status::Ok();
}

// Bytes a decoded segment holds in memory (DecodeBudget::max_memory_bytes).
uint64_t SegmentBytes(const EncodedSegment& g) {
  const Frame& m = g.base_mesh.mesh;
  uint64_t b = g.base_mesh.bytes.size() + g.base_mesh.corner_uvs.size() + g.base_mesh.face_materials.size();
  b += m.positions.size() * sizeof(Vec3) + m.colors.size() * sizeof(Rgb8) + m.uvs.size() * sizeof(Vec2);
  b += (m.triangles.size() + m.uv_triangles.size()) * sizeof(Triangle) + m.triangle_materials.size() * 4;
  b += g.graph.vertex_node.size() * 4 + g.graph.nodes.size() * sizeof(GraphNode);
  for (const GraphNode& n : g.graph.nodes) b += n.lower_neighbors.size() * 4;
  b += g.tracks.positions.size() * sizeof(Vec3) + g.tracks.rotations.size() * sizeof(Eigen::Quaterniond) +
       g.tracks.status.size();
  b += g.binding.vertices.size() * sizeof(g.binding.vertices[0]);
  if (g.corrections) b += g.corrections->values.size() * sizeof(g.corrections->values[0]);
  for (const FramePatch& p : g.patches) {
    const Frame& pm = p.mesh.mesh;
    b += p.removed.size() * 4 + p.mesh.bytes.size() + p.mesh.face_materials.size();
    b += pm.positions.size() * sizeof(Vec3) + pm.colors.size() * sizeof(Rgb8) + pm.uvs.size() * sizeof(Vec2);
    b += (pm.triangles.size() + pm.uv_triangles.size()) * sizeof(Triangle) + pm.triangle_materials.size() * 4;
  }
  return b;
}

// What decoding a TRCK / CORR payload allocates, per item its counts
// declare (track_codec.cpp: the quantised grids, then the tracks;
// correction_codec.cpp: the values, and per vertex its context buffers).
constexpr uint64_t kTrackDecodeBytesPerNodeFrame = 3 * 8 + 32 + 1 + sizeof(Vec3) + sizeof(Eigen::Quaterniond);
constexpr uint64_t kCorrectionDecodeBytesPerVertexFrame = 3 * 4;
constexpr uint64_t kCorrectionDecodeBytesPerVertex = 64;
// What the decoder derives for a CORS segment (BindSegment: the subdivided
// mesh, its binding and correction frames), per subdivided vertex and face.
constexpr uint64_t kSubdividedBytesPerVertex =
    sizeof(Vec3) + sizeof(std::array<SkinInfluence, SkinBinding::kMaxInfluences>) + sizeof(Mat3) + 4;
constexpr uint64_t kSubdividedBytesPerFace = sizeof(Triangle);

// A TRCK or CORR payload starts with two counts (nodes or vertices, then
// frames) that size everything its decoder allocates: they must be the
// segment's, and what they cost must fit in what the budget leaves, before
// the payload is decoded. A payload too short to hold them is left to its
// decoder's own error.
Status CheckDeclaredCounts(const RawChunk& c, const char* what, uint64_t expected_items, uint32_t expected_frames,
                           uint64_t bytes_per_item_frame, uint64_t bytes_per_item, uint64_t budget_left,
                           size_t skip = 0) {
  if (skip > c.payload.size()) return Status::Ok();
  ByteReader r(std::string_view(c.payload).substr(skip), c.offset + 8 + skip);
  uint64_t items = 0, frames = 0;
  if (!r.ReadVarint(&items).ok() || !r.ReadVarint(&frames).ok()) return Status::Ok();
  if (items != expected_items || frames != expected_frames)
    return ChunkError(c, std::string(what) + " of " + std::to_string(items) + " x " + std::to_string(frames) +
                             " frames for a segment of " + std::to_string(expected_items) + " x " +
                             std::to_string(expected_frames) + " frames");
  const uint64_t bytes = items * frames * bytes_per_item_frame + items * bytes_per_item;
  if (bytes > budget_left)
    return ChunkError(c, ResourceExhausted(std::string(what) + ": " + std::to_string(bytes) +
                                           " bytes (estimated decode memory) exceed what the decode budget's "
                                           "max_memory_bytes leaves (" + std::to_string(budget_left) + ")"));
  return Status::Ok();
}

}  // namespace

namespace internal {

Status ContainerParser::CloseSegment() {
  OpenSegment* open = &*open_;
  EncodedSequence* s = s_;
  DecodeBudget budget = budget_;  // what the segments read so far leave to this one
  budget.max_memory_bytes = held_ < budget_.max_memory_bytes ? budget_.max_memory_bytes - held_ : 0;
  EncodedSegment& g = open->seg;
  const char* missing = !open->bmsh ? "BMSH" : (!open->grph ? "GRPH" : (!open->trck ? "TRCK" : nullptr));
  if (missing) return ChunkError(open->segm, std::string("segment has no ") + missing + " chunk");

  auto mesh = DecodeBaseMesh(open->bmsh->payload, budget);
  if (!mesh.ok()) return ChunkError(*open->bmsh, mesh.status());
  g.base_mesh.mesh = std::move(mesh).value();
  g.base_mesh.bytes.assign(open->bmsh->payload.data(), open->bmsh->payload.size());
  const size_t vertices = g.base_mesh.mesh.positions.size();
  if (open->cuvs) {
    if (g.base_mesh.mesh.has_uvs()) return ChunkError(*open->cuvs, "CUVS chunk for a base mesh that has UVs of its own");
    Frame& base = g.base_mesh.mesh;
    const Status uvs = DecodeCornerUvs(open->cuvs->payload, base.triangles, &base.uvs, &base.uv_triangles);
    if (!uvs.ok()) return ChunkError(*open->cuvs, uvs);
    g.base_mesh.corner_uvs.assign(open->cuvs->payload.data(), open->cuvs->payload.size());
  }
  if (open->fmat) {
    if (s->materials.empty()) return ChunkError(*open->fmat, "FMAT chunk in a sequence without a MATL chunk");
    auto ids = DecodeFaceMaterials(open->fmat->payload, g.base_mesh.mesh.triangles.size(),
                                   static_cast<uint32_t>(s->materials.size()));
    if (!ids.ok()) return ChunkError(*open->fmat, ids.status());
    g.base_mesh.mesh.triangle_materials = std::move(ids).value();
    g.base_mesh.face_materials.assign(open->fmat->payload.data(), open->fmat->payload.size());
  }

  auto graph = DecodeGraph(open->grph->payload);
  if (!graph.ok()) return ChunkError(*open->grph, graph.status());
  g.graph = std::move(graph).value();
  if (!g.graph.vertex_node.empty() && g.graph.vertex_node.size() != vertices) {
    return ChunkError(*open->grph, "vertex_node has " + std::to_string(g.graph.vertex_node.size()) +
                                       " entries for a base mesh of " + std::to_string(vertices) + " vertices");
  }
  const uint32_t nodes = static_cast<uint32_t>(g.graph.nodes.size());

  // The budget left once the base mesh, graph and binding so far are held.
  auto budget_left = [&]() {
    const uint64_t used = held_ + SegmentBytes(g);
    return used < budget_.max_memory_bytes ? budget_.max_memory_bytes - used : 0;
  };
  AMRG_RETURN_IF_ERROR(CheckDeclaredCounts(*open->trck, "tracks", nodes, g.frame_count,
                                           kTrackDecodeBytesPerNodeFrame, 0, budget_left()));
  auto tracks = DecodeTracks(open->trck->payload);
  if (!tracks.ok()) return ChunkError(*open->trck, tracks.status());
  g.tracks = std::move(tracks).value();
  if (g.tracks.node_count != nodes || g.tracks.frame_count != g.frame_count) {
    return ChunkError(*open->trck, "tracks of " + std::to_string(g.tracks.node_count) + " nodes x " +
                                       std::to_string(g.tracks.frame_count) + " frames for a segment of " +
                                       std::to_string(nodes) + " nodes x " + std::to_string(g.frame_count) +
                                       " frames");
  }

  if (open->skin) {
    auto binding = DecodeSkinBinding(open->skin->payload, nodes);
    if (!binding.ok()) return ChunkError(*open->skin, binding.status());
    g.binding = std::move(binding).value();
    if (!g.binding.vertices.empty() && g.binding.vertices.size() != vertices) {
      return ChunkError(*open->skin, "binding of " + std::to_string(g.binding.vertices.size()) +
                                         " vertices for a base mesh of " + std::to_string(vertices));
    }
  }
  if (open->sknp) {
    if (open->skin) return ChunkError(*open->sknp, "SKNP chunk in a segment that stores its binding (SKIN)");
    auto parameters = DecodeSkinParameters(open->sknp->payload);
    if (!parameters.ok()) return ChunkError(*open->sknp, parameters.status());
    g.skin_parameters = *parameters;
  }
  if (g.binding.vertices.empty() && !AnyVertexHasANode(g.graph))
    return ChunkError(*open->grph, "no SKIN chunk and no vertex with a node: the segment cannot be decoded");
  if (open->corr) {
    const uint32_t type = TypeOf(open->corr->type);
    const CorrectionCoding coding = type == kChunkCorrections ? CorrectionCoding::kPerFrame : CorrectionCoding::kAdaptive;
    std::string_view payload = open->corr->payload;
    size_t corrected_vertices = vertices;
    std::vector<Triangle> subdivided;  // CORS, CORW: the neighbours of the subdivided mesh's vertices
    if (type == kChunkSubdividedCorrections || type == kChunkWeldedCorrections) {
      ByteReader r(payload, open->corr->offset + 8);
      uint32_t levels = 0;
      Status read = r.ReadVarintMax32(kMaxSubdivisionLevels, "subdivision levels", &levels);
      if (read.ok() && levels == 0 && type == kChunkSubdividedCorrections)
        read = r.Invalid("subdivision levels 0 (CORA holds corrections on the base mesh)");
      if (!read.ok()) return ChunkError(*open->corr, read);
      g.welded_corrections = type == kChunkWeldedCorrections;
      // The finer faces (4^levels per base face) are held while the values
      // decode, and the decoder's subdivided mesh later: charged first.
      const uint64_t faces = g.base_mesh.mesh.triangles.size() << (2 * levels);
      if (faces * (sizeof(Triangle) + kSubdividedBytesPerFace) > budget_left())
        return ChunkError(*open->corr, ResourceExhausted("subdivided corrections: " + std::to_string(faces) +
                                                         " faces exceed what the decode budget's max_memory_bytes leaves"));
      auto fine = SubdivideTriangles(g.base_mesh.mesh.triangles, vertices, levels, &corrected_vertices);
      if (!fine.ok()) return ChunkError(*open->corr, fine.status());
      subdivided = std::move(fine).value();
      g.subdivision_levels = levels;
      payload = r.rest();
    }
    AMRG_RETURN_IF_ERROR(CheckDeclaredCounts(*open->corr, "corrections", corrected_vertices, g.frame_count,
                                             kCorrectionDecodeBytesPerVertexFrame,
                                             kCorrectionDecodeBytesPerVertex +
                                                 (g.subdivision_levels > 0 ? kSubdividedBytesPerVertex : 0),
                                             budget_left(), open->corr->payload.size() - payload.size()));
    auto corrections = DecodeVertexCorrections(
        payload, g.subdivision_levels > 0 ? subdivided : g.base_mesh.mesh.triangles, coding);
    if (!corrections.ok()) return ChunkError(*open->corr, corrections.status());
    if (corrections->vertex_count != corrected_vertices || corrections->frame_count != g.frame_count)
      return ChunkError(*open->corr, "corrections of " + std::to_string(corrections->vertex_count) + " vertices x " +
                                         std::to_string(corrections->frame_count) + " frames for a segment of " +
                                         std::to_string(corrected_vertices) + " vertices x " +
                                         std::to_string(g.frame_count) + " frames");
    g.corrections = std::move(corrections).value();
  }
  if (open->ptch) {
    const std::string type = PrintableType(open->ptch->type);
    if (!g.corrections) return ChunkError(*open->ptch, type + " chunk in a segment without corrections");
    const PatchedSegmentShape shape = ShapeOfPatchedSegment(g, static_cast<uint32_t>(s->materials.size()));
    DecodeBudget left = budget_;
    left.max_memory_bytes = budget_left();
    auto patches = DecodeFramePatches(open->ptch->payload, open->ptch->offset + 8, shape,
                                      TypeOf(open->ptch->type) == kChunkCodedPatches ? PatchCoding::kContexts : PatchCoding::kGaps,
                                      left);
    if (!patches.ok()) return ChunkError(*open->ptch, patches.status());
    g.patches = std::move(patches).value();
  }
  held_ += SegmentBytes(g);
  s->segments.push_back(std::move(g));
  open_.reset();
  return Status::Ok();
}

// Material texture indices name TEXR / TEXA chunks, which may come in any
// order before the first SEGM: checked once the sequence scope ends.
Status ContainerParser::EndSequenceScope(const RawChunk& c) {
  if (scope_checked_) return Status::Ok();
  scope_checked_ = true;
  const EncodedSequence* s = s_;
  if (!s->extra_textures.empty() && !have_materials_) return ChunkError(c, "TEXA chunk(s) without a MATL chunk");
  if (!s->extra_textures.empty() && !have_texture_) return ChunkError(c, "TEXA chunk(s) without a TEXR chunk");
  const size_t textures = (have_texture_ ? 1 : 0) + s->extra_textures.size();
  for (size_t i = 0; i < s->materials.size(); ++i)
    if (s->materials[i].texture != kInvalidIndex && s->materials[i].texture >= textures)
      return ChunkError(c, "material " + std::to_string(i) + " names texture " +
                               std::to_string(s->materials[i].texture) + " of " + std::to_string(textures));
  return Status::Ok();
}

void ContainerParser::BeginSegment(uint32_t index, uint32_t first_frame, uint32_t segment_count) {
  scope_checked_ = true;
  head_segment_count_ = segment_count;
  next_segment_ = index;
  next_frame_ = first_frame;
  held_ = 0;
  open_.reset();
  s_->segments.clear();
}

Status ContainerParser::FinishSegment(const RawChunk& at) {
  if (!open_) return ChunkError(at, "no segment starts here");
  return CloseSegment();
}

// The index must say what the file holds: the segments' frame counts and the
// offsets of their SEGM chunks, and the index itself right after the last.
Status ContainerParser::CheckIndex(const RawChunk& c, const FrameIndex& index) const {
  if (index.segments.size() != starts_.size())
    return ChunkError(c, "frame index of " + std::to_string(index.segments.size()) + " segments in a file of " +
                             std::to_string(starts_.size()));
  for (size_t k = 0; k < starts_.size(); ++k) {
    const SegmentLocation& l = index.segments[k];
    if (l.offset != starts_[k].offset || l.frame_count != starts_[k].frame_count)
      return ChunkError(c, "frame index entry " + std::to_string(k) + " (offset " + std::to_string(l.offset) +
                               ", " + std::to_string(l.frame_count) + " frames) disagrees with segment " +
                               std::to_string(k) + " (offset " + std::to_string(starts_[k].offset) + ", " +
                               std::to_string(starts_[k].frame_count) + " frames)");
  }
  const SegmentLocation& last = index.segments.back();
  if (last.offset + last.bytes != c.offset)
    return ChunkError(c, "the frame index's last segment ends at offset " + std::to_string(last.offset + last.bytes) +
                             ", not where the index starts");
  return Status::Ok();
}

Status ContainerParser::Feed(const RawChunk& c) {
  const uint32_t count = chunks_++;
  if (ended_) return ChunkError(c, "a chunk after END");
  if (c.stored_crc != c.computed_crc) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "CRC mismatch (stored %08x, computed %08x)", c.stored_crc, c.computed_crc);
    return ChunkError(c, buf);
  }
  EncodedSequence* s = s_;
  const uint32_t type = TypeOf(c.type);
  const bool in_sequence_scope = !scope_checked_;
  if (count == 0 && in_sequence_scope) {
    if (type != kChunkHead) return ChunkError(c, "the first chunk must be HEAD");
    HeadInfo head;
    Status st = DecodeHead(c, s, &head);
    if (st.ok() && s->frame_count > budget_.max_frames) {
      st = ResourceExhausted(std::to_string(s->frame_count) + " frames exceed the decode budget's max_frames " +
                             std::to_string(budget_.max_frames));
    }
    if (!st.ok()) return ChunkError(c, st);
    head_segment_count_ = head.segment_count;
    return Status::Ok();
  }
  if (index_seen_ && type != kChunkEnd) return ChunkError(c, "the frame index (FIDX) must be the last chunk before END");
  switch (type) {
    case kChunkHead:
      return ChunkError(c, "a second HEAD chunk");
    case kChunkTexture: {
      if (!in_sequence_scope) return ChunkError(c, "TEXR must come before the first SEGM");
      if (have_texture_) return ChunkError(c, "a second TEXR chunk");
      EncodedTexture t;
      Status st = DecodeTexture(c, &t);
      if (!st.ok()) return ChunkError(c, st);
      s->texture = std::move(t);
      have_texture_ = true;
      return Status::Ok();
    }
    case kChunkExtraTexture: {
      if (!in_sequence_scope) return ChunkError(c, "TEXA must come before the first SEGM");
      if (s->extra_textures.size() + 1 >= ContainerLimits::kMaxMaterials) return ChunkError(c, "too many TEXA chunks");
      EncodedTexture t;
      Status st = DecodeTexture(c, &t);
      if (!st.ok()) return ChunkError(c, st);
      s->extra_textures.push_back(std::move(t));
      return Status::Ok();
    }
    case kChunkMaterials: {
      if (!in_sequence_scope) return ChunkError(c, "MATL must come before the first SEGM");
      if (have_materials_) return ChunkError(c, "a second MATL chunk");
      Status st = DecodeMaterials(c, &s->materials);
      if (!st.ok()) return ChunkError(c, st);
      have_materials_ = true;
      return Status::Ok();
    }
    case kChunkSegment: {
      AMRG_RETURN_IF_ERROR(EndSequenceScope(c));
      if (open_) AMRG_RETURN_IF_ERROR(CloseSegment());
      uint32_t seg_index, first, frames;
      const Status st = DecodeSegmentHeader(c.payload, c.offset + 8, &seg_index, &first, &frames);
      if (!st.ok()) return ChunkError(c, st);
      if (seg_index != next_segment_ || seg_index >= head_segment_count_) {
        return ChunkError(c, "segment index " + std::to_string(seg_index) + ", expected " +
                                 std::to_string(next_segment_) + " of " + std::to_string(head_segment_count_));
      }
      if (first != next_frame_ || frames == 0 || uint64_t{first} + frames > s->frame_count) {
        return ChunkError(c, "segment frames [" + std::to_string(first) + ", +" + std::to_string(frames) +
                                 ") do not continue at frame " + std::to_string(next_frame_) + " of " +
                                 std::to_string(s->frame_count));
      }
      ++next_segment_;
      next_frame_ = uint64_t{first} + frames;
      starts_.push_back({c.offset, frames});
      open_.emplace();
      open_->segm = c;
      open_->seg.first_frame = first;
      open_->seg.frame_count = frames;
      return Status::Ok();
    }
    case kChunkBaseMesh:
    case kChunkGraph:
    case kChunkSkin:
    case kChunkTracks:
    case kChunkCornerUvs:
    case kChunkSkinParameters:
    case kChunkFaceMaterials:
    case kChunkCorrections:
    case kChunkAdaptiveCorrections:
    case kChunkSubdividedCorrections:
    case kChunkWeldedCorrections:
    case kChunkPatches:
    case kChunkCodedPatches: {
      if (!open_) return ChunkError(c, "segment chunk outside a segment (no SEGM before it)");
      OpenSegment& o = *open_;
      std::optional<RawChunk>& slot = type == kChunkBaseMesh ? o.bmsh
                                      : type == kChunkGraph  ? o.grph
                                      : type == kChunkSkin   ? o.skin
                                      : type == kChunkTracks ? o.trck
                                      : type == kChunkCornerUvs ? o.cuvs
                                      : type == kChunkFaceMaterials ? o.fmat
                                      : type == kChunkSkinParameters ? o.sknp
                                      : type == kChunkPatches || type == kChunkCodedPatches ? o.ptch
                                                                     : o.corr;
      if (slot) {
        // CORR, CORA, CORS and CORW share one slot: a segment has one set
        // of corrections; PTCH and PTCA one of patches.
        const bool patches = type == kChunkPatches || type == kChunkCodedPatches;
        const std::string what = slot->type == c.type ? PrintableType(c.type) + " chunk"
                                                      : std::string(patches ? "patches" : "corrections") + " chunk (" +
                                                            PrintableType(slot->type) + " and " +
                                                            PrintableType(c.type) + ")";
        return ChunkError(c, "a second " + what + " in segment " + std::to_string(next_segment_ - 1));
      }
      slot = c;
      return Status::Ok();
    }
    case kChunkFrameIndex: {
      AMRG_RETURN_IF_ERROR(EndSequenceScope(c));
      if (open_) AMRG_RETURN_IF_ERROR(CloseSegment());
      if (starts_.empty()) return ChunkError(c, "a frame index (FIDX) before any segment");
      AMRG_ASSIGN_OR_RETURN(FrameIndex index, DecodeFrameIndex(c));
      AMRG_RETURN_IF_ERROR(CheckIndex(c, index));
      index_seen_ = true;
      return Status::Ok();
    }
    case kChunkEnd: {
      if (!c.payload.empty()) return ChunkError(c, "END chunk is not empty");
      AMRG_RETURN_IF_ERROR(EndSequenceScope(c));
      if (open_) AMRG_RETURN_IF_ERROR(CloseSegment());
      if (next_segment_ != head_segment_count_ || next_frame_ != s->frame_count) {
        return ChunkError(c, "file ends after " + std::to_string(next_segment_) + " of " +
                                 std::to_string(head_segment_count_) + " segments, " + std::to_string(next_frame_) +
                                 " of " + std::to_string(s->frame_count) + " frames");
      }
      ended_ = true;
      return Status::Ok();
    }
    default: {
      // Unknown chunk: not interpreted, kept verbatim in its scope.
      std::vector<ExtraChunk>& extras = open_ ? open_->seg.extra_chunks : s->extra_chunks;
      if (extras.size() >= ContainerLimits::kMaxExtraChunks) return ChunkError(c, "more than 1024 unknown chunks");
      extras.push_back(ExtraChunk{std::string(c.type), std::string(c.payload)});
      return Status::Ok();
    }
  }
}

namespace {

Status DecodeFrameIndexPayload(const RawChunk& c, FrameIndex* out) {
  FrameIndex& index = *out;
  ByteReader r(c.payload, c.offset + 8);
  uint32_t segments;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxSegments, "segment count", &segments));
  if (segments == 0) return r.Invalid("frame index of 0 segments");
  // Each entry takes at least 2 bytes, the trailer 4: no allocation beyond the payload.
  if (uint64_t{segments} * 2 + 4 > r.remaining()) return r.Truncated("segments", uint64_t{segments} * 2);
  index.segments.resize(segments);
  uint64_t offset, frame = 0;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax(c.offset, "first segment offset", &offset));
  if (offset < kFileHeaderBytes + kChunkOverhead) return r.Invalid("first segment offset before HEAD's end");
  for (SegmentLocation& l : index.segments) {
    uint64_t bytes;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxFrames, "frame count", &l.frame_count));
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(c.offset, "segment bytes", &bytes));
    if (l.frame_count == 0) return r.Invalid("a segment of 0 frames");
    if (bytes < kChunkOverhead) return r.Invalid("a segment of " + std::to_string(bytes) + " bytes");
    if (offset + bytes > c.offset) return r.Invalid("segments run past the frame index");
    l.first_frame = static_cast<uint32_t>(frame);
    l.offset = offset;
    l.bytes = bytes;
    frame += l.frame_count;
    offset += bytes;
    if (frame > ContainerLimits::kMaxFrames) return r.Invalid("more than 2^20 frames");
  }
  uint32_t trailer;
  AMRG_RETURN_IF_ERROR(r.ReadU32(&trailer));
  if (trailer != c.payload.size())
    return r.Invalid("payload length " + std::to_string(trailer) + " in the trailer, " +
                             std::to_string(c.payload.size()) + " in the chunk");
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s)");
  return Status::Ok();
}

}  // namespace

StatusOr<FrameIndex> DecodeFrameIndex(const RawChunk& c) {
  FrameIndex index;
  const Status st = DecodeFrameIndexPayload(c, &index);
  if (!st.ok()) return ChunkError(c, st);
  return index;
}

}  // namespace internal

namespace {

Status ReadInto(std::string_view bytes, EncodedSequence* s, const DecodeBudget& budget) {
  ContainerHeader header;
  AMRG_RETURN_IF_ERROR(CheckFileHeader(bytes, &header));
  ContainerParser parser(s, budget);
  size_t pos = kFileHeaderBytes;
  for (uint32_t index = 0; !parser.ended(); ++index) {
    if (pos == bytes.size()) {
      return InvalidData("truncated: the file ends at offset " + std::to_string(pos) +
                         (index == 0 ? std::string(" right after the header")
                                     : " after chunk #" + std::to_string(index - 1)) +
                         " without an END chunk");
    }
    RawChunk c;
    AMRG_RETURN_IF_ERROR(NextChunk(bytes, pos, 0, index, &c));
    pos += kChunkOverhead + c.payload.size();
    AMRG_RETURN_IF_ERROR(parser.Feed(c));
  }
  if (pos != bytes.size())
    return InvalidData(std::to_string(bytes.size() - pos) + " trailing byte(s) after the END chunk at offset " +
                       std::to_string(pos));
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Equality
// ---------------------------------------------------------------------------

class Diff {
 public:
  explicit Diff(std::string* out) : out_(out) {}
  template <typename T>
  bool Field(const std::string& name, const T& a, const T& b) {
    if (a == b) return true;
    if (out_) *out_ = name;
    return false;
  }
  template <typename T, typename Eq>
  bool List(const std::string& name, const std::vector<T>& a, const std::vector<T>& b, Eq eq) {
    if (a.size() != b.size()) {
      if (out_) *out_ = name + ".size()";
      return false;
    }
    for (size_t i = 0; i < a.size(); ++i) {
      if (!eq(name + "[" + std::to_string(i) + "]", a[i], b[i])) return false;
    }
    return true;
  }
  template <typename T>
  bool List(const std::string& name, const std::vector<T>& a, const std::vector<T>& b) {
    return List(name, a, b, [this](const std::string& n, const T& x, const T& y) { return Field(n, x, y); });
  }

 private:
  std::string* out_;
};

bool SameFrame(Diff& d, const std::string& n, const Frame& a, const Frame& b) {
  return d.List(n + ".positions", a.positions, b.positions) && d.List(n + ".triangles", a.triangles, b.triangles) &&
         d.List(n + ".uvs", a.uvs, b.uvs) && d.List(n + ".uv_triangles", a.uv_triangles, b.uv_triangles) &&
         d.List(n + ".colors", a.colors, b.colors) && d.Field(n + ".texture_path", a.texture_path, b.texture_path) &&
         d.Field(n + ".material_name", a.material_name, b.material_name) &&
         d.List(n + ".materials", a.materials, b.materials) &&
         d.List(n + ".triangle_materials", a.triangle_materials, b.triangle_materials);
}

bool SameExtras(Diff& d, const std::string& n, const std::vector<ExtraChunk>& a, const std::vector<ExtraChunk>& b) {
  return d.List(n, a, b, [&d](const std::string& m, const ExtraChunk& x, const ExtraChunk& y) {
    return d.Field(m + ".type", x.type, y.type) && d.Field(m + ".payload", x.payload, y.payload);
  });
}

bool SameCorrections(Diff& d, const std::string& n, const std::optional<VertexCorrections>& a,
                     const std::optional<VertexCorrections>& b) {
  if (a.has_value() != b.has_value()) return d.Field(n + " (present)", a.has_value(), b.has_value());
  if (!a) return true;
  auto same_steps = [&d](const std::string& m, const CorrectionSteps& x, const CorrectionSteps& y) {
    return d.Field(m + ".normal", x.normal, y.normal) && d.Field(m + ".tangent", x.tangent, y.tangent);
  };
  return d.List(n + ".steps", a->steps, b->steps, same_steps) &&
         d.Field(n + ".coding", static_cast<int>(a->coding), static_cast<int>(b->coding)) &&
         d.Field(n + ".vertex_count", a->vertex_count, b->vertex_count) &&
         d.Field(n + ".frame_count", a->frame_count, b->frame_count) &&
         (a->values == b->values || d.List(n + ".values", a->values, b->values));  // names the first difference
}

bool SameSegment(Diff& d, const std::string& n, const EncodedSegment& a, const EncodedSegment& b) {
  if (!d.Field(n + ".first_frame", a.first_frame, b.first_frame) ||
      !d.Field(n + ".frame_count", a.frame_count, b.frame_count) ||
      !d.Field(n + ".base_mesh.bytes", a.base_mesh.bytes, b.base_mesh.bytes) ||
      !d.Field(n + ".base_mesh.corner_uvs", a.base_mesh.corner_uvs, b.base_mesh.corner_uvs) ||
      !d.Field(n + ".base_mesh.face_materials", a.base_mesh.face_materials, b.base_mesh.face_materials) ||
      !SameFrame(d, n + ".base_mesh.mesh", a.base_mesh.mesh, b.base_mesh.mesh)) {
    return false;
  }
  auto same_node = [&d](const std::string& m, const GraphNode& x, const GraphNode& y) {
    return d.Field(m + ".level", x.level, y.level) && d.Field(m + ".interval", x.interval, y.interval) &&
           d.Field(m + ".parent", x.parent, y.parent) &&
           d.List(m + ".lower_neighbors", x.lower_neighbors, y.lower_neighbors);
  };
  if (!d.List(n + ".graph.nodes", a.graph.nodes, b.graph.nodes, same_node) ||
      !d.List(n + ".graph.vertex_node", a.graph.vertex_node, b.graph.vertex_node)) {
    return false;
  }
  auto same_influences = [&d](const std::string& m, const std::array<SkinInfluence, 4>& x,
                              const std::array<SkinInfluence, 4>& y) {
    for (int i = 0; i < 4; ++i) {
      if (!d.Field(m + "[" + std::to_string(i) + "].node", x[i].node, y[i].node) ||
          !d.Field(m + "[" + std::to_string(i) + "].weight", x[i].weight, y[i].weight)) {
        return false;
      }
    }
    return true;
  };
  if (a.skin_parameters.has_value() != b.skin_parameters.has_value()) {
    d.Field(n + ".skin_parameters (present)", a.skin_parameters.has_value(), b.skin_parameters.has_value());
    return false;
  }
  if (a.skin_parameters &&
      (!d.Field(n + ".skin_parameters.spread_milli", a.skin_parameters->spread_milli, b.skin_parameters->spread_milli) ||
       !d.Field(n + ".skin_parameters.max_steps", a.skin_parameters->max_steps, b.skin_parameters->max_steps)))
    return false;
  if (!d.Field(n + ".binding.weight_one", a.binding.weight_one, b.binding.weight_one) ||
      !d.List(n + ".binding.vertices", a.binding.vertices, b.binding.vertices, same_influences)) {
    return false;
  }
  const NodeTracks& s = a.tracks;
  const NodeTracks& t = b.tracks;
  auto same_quat = [&d](const std::string& m, const Eigen::Quaterniond& x, const Eigen::Quaterniond& y) {
    return d.Field(m, x.coeffs(), y.coeffs());
  };
  return d.Field(n + ".tracks.node_count", s.node_count, t.node_count) &&
         d.Field(n + ".tracks.frame_count", s.frame_count, t.frame_count) &&
         d.Field(n + ".tracks.step", s.step, t.step) &&
         ((s.rotations.empty() && t.rotations.empty()) ||  // rotation_bits only matters with rotations
          d.Field(n + ".tracks.rotation_bits", s.rotation_bits, t.rotation_bits)) &&
         d.List(n + ".tracks.positions", s.positions, t.positions) &&
         d.List(n + ".tracks.rotations", s.rotations, t.rotations, same_quat) &&
         d.List(n + ".tracks.status", s.status, t.status) && SameCorrections(d, n + ".corrections", a.corrections, b.corrections) &&
         d.Field(n + ".subdivision_levels", a.subdivision_levels, b.subdivision_levels) &&
         d.Field(n + ".welded_corrections", a.welded_corrections, b.welded_corrections) &&
         d.List(n + ".patches", a.patches, b.patches,
                [&d](const std::string& m, const FramePatch& x, const FramePatch& y) {
                  return d.Field(m + ".frame", x.frame, y.frame) && d.List(m + ".removed", x.removed, y.removed) &&
                         d.Field(m + ".mesh.bytes", x.mesh.bytes, y.mesh.bytes) &&
                         d.Field(m + ".mesh.face_materials", x.mesh.face_materials, y.mesh.face_materials);
                }) &&
         SameExtras(d, n + ".extra_chunks", a.extra_chunks, b.extra_chunks);
}

}  // namespace

StatusOr<std::string> EncodeSegmentCorrections(const EncodedSegment& g, std::vector<size_t>* frame_bytes) {
  if (!g.corrections) return InvalidArgument("the segment has no corrections to encode");
  // The corrected mesh's faces: the base mesh's, or the subdivided mesh's
  // (derived already where the segment is bound).
  const std::vector<Triangle>* triangles = &g.base_mesh.mesh.triangles;
  std::vector<Triangle> derived;
  if (g.subdivision_levels > 0) {
    const bool bound = g.subdivided_mesh.positions.size() == g.corrections->vertex_count &&
                       g.subdivided_mesh.triangles.size() == g.base_mesh.mesh.triangles.size()
                                                                 << (2 * g.subdivision_levels);
    if (!bound) {
      size_t vertices = 0;
      AMRG_ASSIGN_OR_RETURN(derived, SubdivideTriangles(g.base_mesh.mesh.triangles, g.base_mesh.mesh.positions.size(),
                                                        g.subdivision_levels, &vertices));
    }
    triangles = bound ? &g.subdivided_mesh.triangles : &derived;
  }
  AMRG_ASSIGN_OR_RETURN(std::string values, EncodeVertexCorrections(*g.corrections, *triangles, frame_bytes));
  if (g.subdivision_levels == 0 && !g.welded_corrections) return values;  // CORR, CORA
  std::string out;
  ByteWriter(&out).PutVarint(g.subdivision_levels);  // CORS, CORW: the levels first
  return out + values;
}

namespace {

// Segment `index`'s chunks, appended to `out` in the reference order.
Status AppendSegmentChunks(const EncodedSegment& g, uint32_t index, std::string* out) {
  const std::string w = "segments[" + std::to_string(index) + "]";
  PutChunk(out, kChunkSegment, EncodeSegmentHeader(index, g.first_frame, g.frame_count));
  PutChunk(out, kChunkBaseMesh, g.base_mesh.bytes);
  if (!g.base_mesh.corner_uvs.empty()) PutChunk(out, kChunkCornerUvs, g.base_mesh.corner_uvs);
  if (!g.base_mesh.face_materials.empty()) PutChunk(out, kChunkFaceMaterials, g.base_mesh.face_materials);
  auto graph = EncodeGraph(g.graph);
  if (!graph.ok()) return Status(graph.status().code(), w + "." + graph.status().message());
  PutChunk(out, kChunkGraph, *graph);
  if (!g.binding.vertices.empty()) {
    auto skin = EncodeSkinBinding(g.binding, static_cast<uint32_t>(g.graph.nodes.size()));
    if (!skin.ok()) return Status(skin.status().code(), w + "." + skin.status().message());
    PutChunk(out, kChunkSkin, *skin);
  }
  if (g.skin_parameters) {
    auto parameters = EncodeSkinParameters(*g.skin_parameters);
    if (!parameters.ok()) return Status(parameters.status().code(), w + "." + parameters.status().message());
    PutChunk(out, kChunkSkinParameters, *parameters);
  }
  auto tracks = EncodeTracks(g.tracks);
  if (!tracks.ok()) return Status(tracks.status().code(), w + "." + tracks.status().message());
  PutChunk(out, kChunkTracks, *tracks);
  if (g.corrections) {
    auto corrections = EncodeSegmentCorrections(g);
    if (!corrections.ok()) return Status(corrections.status().code(), w + "." + corrections.status().message());
    PutChunk(out,
             g.welded_corrections                                   ? kChunkWeldedCorrections
             : g.subdivision_levels > 0                             ? kChunkSubdividedCorrections
             : g.corrections->coding == CorrectionCoding::kAdaptive ? kChunkAdaptiveCorrections
                                                                    : kChunkCorrections,
             *corrections);
  }
  if (!g.patches.empty()) {
    auto patches = EncodeSmallerFramePatches(g.patches, ShapeOfPatchedSegment(g, 0));
    if (!patches.ok()) return Status(patches.status().code(), w + "." + patches.status().message());
    PutChunk(out, patches->coding == PatchCoding::kContexts ? kChunkCodedPatches : kChunkPatches, patches->payload);
  }
  for (const ExtraChunk& e : g.extra_chunks) PutChunk(out, TypeOf(e.type), e.payload);
  return Status::Ok();
}

// The frame index (FIDX) of `segments` (frame count, bytes), the first of
// which starts at `first_segment`, then END: the end of every file.
std::string FrameIndexAndEnd(uint64_t first_segment, const std::vector<std::pair<uint32_t, uint64_t>>& segments) {
  std::string out;
  if (!segments.empty()) {
    std::string payload;
    ByteWriter w(&payload);
    w.PutVarint(segments.size());
    w.PutVarint(first_segment);
    for (const auto& [frames, bytes] : segments) {
      w.PutVarint(frames);
      w.PutVarint(bytes);
    }
    w.PutU32(static_cast<uint32_t>(payload.size() + 4));  // the trailer: a reader finds the index from the end
    PutChunk(&out, kChunkFrameIndex, payload);
  }
  PutChunk(&out, kChunkEnd, {});
  return out;
}

// Appends FrameIndexAndEnd for the segments that start at `first_segment` of
// `out` and run to its end: chunks copied with their CRCs checked, so only
// the framing is read (type and length; no CRC recomputed).
void AppendFrameIndexAndEnd(size_t first_segment, std::string* out) {
  std::vector<std::pair<uint32_t, uint64_t>> segments;  // frame count, bytes
  for (size_t pos = first_segment; pos + kChunkOverhead <= out->size();) {
    uint32_t length = 0;
    for (int i = 0; i < 4; ++i) length |= uint32_t{static_cast<uint8_t>((*out)[pos + 4 + i])} << (8 * i);
    if (TypeOf(std::string_view(*out).substr(pos, 4)) == kChunkSegment) {
      uint32_t index = 0, first = 0, count = 0;
      (void)DecodeSegmentHeader(std::string_view(*out).substr(pos + 8, length), pos + 8, &index, &first, &count);
      segments.push_back({count, 0});
    }
    assert(!segments.empty());  // the first chunk is a SEGM
    segments.back().second += kChunkOverhead + length;
    pos += kChunkOverhead + length;
  }
  *out += FrameIndexAndEnd(first_segment, segments);
}

}  // namespace

// ---------------------------------------------------------------------------
// Public API
// ---------------------------------------------------------------------------

StatusOr<std::string> WriteContainer(const EncodedSequence& sequence, const ContainerOptions& options) {
  AMRG_RETURN_IF_ERROR(ValidateSequence(sequence));
  std::string out = HeadBytes(sequence, sequence.segments.size());
  const size_t first_segment = out.size();
  std::vector<std::pair<uint32_t, uint64_t>> segments;  // frame count, bytes: the index
  for (size_t i = 0; i < sequence.segments.size(); ++i) {
    const size_t before = out.size();
    AMRG_RETURN_IF_ERROR(AppendSegmentChunks(sequence.segments[i], static_cast<uint32_t>(i), &out));
    segments.push_back({sequence.segments[i].frame_count, out.size() - before});
  }
  out += FrameIndexAndEnd(first_segment, segments);
  if (options.verify) {
    auto back = ReadContainer(out);
    if (!back.ok()) return Internal("verify: the written file does not read back: " + back.status().message());
    std::string diff;
    if (!Equal(sequence, *back, &diff)) {
      return InvalidArgument("verify: " + diff + " does not survive the round trip (use the canonical base mesh "
                             "from EncodeBaseMeshCanonical and tracks from QuantizeTracks)");
    }
  }
  return out;
}

StatusOr<std::string> WriteContainerWithSegmentChunks(const EncodedSequence& header, uint32_t segment_count,
                                                      std::string_view segment_chunks) {
  AMRG_RETURN_IF_ERROR(ValidateHeader(header, segment_count));
  std::string out = HeadBytes(header, segment_count);
  const size_t first_segment = out.size();
  out.append(segment_chunks.data(), segment_chunks.size());
  AppendFrameIndexAndEnd(first_segment, &out);
  return out;
}

StatusOr<std::string> WriteSegmentChunks(const EncodedSegment& segment, uint32_t index, uint64_t first_frame,
                                         bool has_materials) {
  if (index >= ContainerLimits::kMaxSegments) return InvalidArgument("too many segments");
  AMRG_RETURN_IF_ERROR(ValidateSegment(segment, index, first_frame, has_materials));
  std::string out;
  AMRG_RETURN_IF_ERROR(AppendSegmentChunks(segment, index, &out));
  return out;
}

StatusOr<std::unique_ptr<ContainerFileWriter>> ContainerFileWriter::Create(const std::string& path) {
  std::unique_ptr<ContainerFileWriter> w(new ContainerFileWriter());
  w->path_ = path;
  const size_t slash = path.find_last_of('/');
  std::string spill = (slash == std::string::npos ? std::string() : path.substr(0, slash + 1)) + ".amrg-spill.XXXXXX";
  const int fd = ::mkstemp(spill.data());
  if (fd < 0) return IoError(path + ": cannot create a spill file beside it (" + std::strerror(errno) + ")");
  ::unlink(spill.c_str());  // unnamed from here on: gone with the last descriptor
  w->spill_ = ::fdopen(fd, "w+b");
  if (!w->spill_) {
    ::close(fd);
    return IoError(path + ": cannot open the spill file (" + std::strerror(errno) + ")");
  }
  return w;
}

ContainerFileWriter::~ContainerFileWriter() {
  if (spill_) std::fclose(spill_);
}

StatusOr<std::string> ContainerFileWriter::Add(const EncodedSegment& segment, bool has_materials) {
  AMRG_ASSIGN_OR_RETURN(std::string chunks, WriteSegmentChunks(segment, static_cast<uint32_t>(segments_.size()),
                                                               next_frame_, has_materials));
  if (std::fwrite(chunks.data(), 1, chunks.size(), spill_) != chunks.size())
    return IoError(path_ + ": cannot write the spill file (" + std::strerror(errno) + ")");
  segments_.push_back({segment.frame_count, chunks.size()});
  next_frame_ += segment.frame_count;
  return chunks;
}

StatusOr<uint64_t> ContainerFileWriter::Finish(const EncodedSequence& header) {
  AMRG_RETURN_IF_ERROR(ValidateHeader(header, segments_.size()));
  if (next_frame_ != header.frame_count)
    return InvalidArgument("segments cover " + std::to_string(next_frame_) + " of " +
                           std::to_string(header.frame_count) + " frames");
  const std::string head = HeadBytes(header, segments_.size());
  const std::string tail = FrameIndexAndEnd(head.size(), segments_);
  if (std::fflush(spill_) != 0 || std::fseek(spill_, 0, SEEK_SET) != 0)
    return IoError(path_ + ": cannot read the spill file back (" + std::strerror(errno) + ")");
  uint64_t size = head.size() + tail.size();
  const Status written = WriteFileAtomicWith(path_, [&](std::FILE* f) -> Status {
    auto put = [&](const char* data, size_t n) {
      return std::fwrite(data, 1, n, f) == n ? Status::Ok()
                                             : IoError(path_ + ": write failed (" + std::strerror(errno) + ")");
    };
    AMRG_RETURN_IF_ERROR(put(head.data(), head.size()));
    std::string block(1 << 20, '\0');
    for (size_t n; (n = std::fread(block.data(), 1, block.size(), spill_)) > 0; size += n)
      AMRG_RETURN_IF_ERROR(put(block.data(), n));
    if (std::ferror(spill_)) return IoError(path_ + ": cannot read the spill file back");
    return put(tail.data(), tail.size());
  });
  if (!written.ok()) return written;
  return size;
}

StatusOr<uint32_t> CopySegmentChunks(std::string_view file, uint32_t first_segment, uint32_t frame_shift,
                                     std::string* out) {
  AMRG_ASSIGN_OR_RETURN(std::vector<ChunkInfo> chunks, ListChunks(file));
  uint32_t segments = 0;
  for (const ChunkInfo& c : chunks) {
    if (c.segment < 0) continue;
    if (!c.crc_ok) return InvalidData("chunk " + c.type + " at offset " + std::to_string(c.offset) + ": CRC mismatch");
    if (TypeOf(c.type) != kChunkSegment) {  // type, length, payload, CRC: verbatim
      out->append(file.substr(c.offset, 12 + uint64_t{c.length}));
      continue;
    }
    uint32_t index, first, count;
    AMRG_RETURN_IF_ERROR(DecodeSegmentHeader(file.substr(c.offset + 8, c.length), c.offset + 8, &index, &first, &count));
    if (uint64_t{first} + frame_shift > ContainerLimits::kMaxFrames ||
        uint64_t{first_segment} + segments >= ContainerLimits::kMaxSegments)
      return InvalidArgument("segment " + std::to_string(index) + " shifted past the limits");
    PutChunk(out, kChunkSegment, EncodeSegmentHeader(first_segment + segments, first + frame_shift, count));
    ++segments;
  }
  return segments;
}

StatusOr<EncodedSequence> ReadContainer(std::string_view bytes, const DecodeBudget& budget) {
  EncodedSequence s;
  AMRG_RETURN_IF_ERROR(ReadInto(bytes, &s, budget));
  return s;
}

StatusOr<ContainerHeader> ReadContainerHeader(std::string_view bytes) {
  ContainerHeader h;
  AMRG_RETURN_IF_ERROR(CheckFileHeader(bytes, &h));
  return h;
}

bool IsCorrectionsChunk(std::string_view type) {
  return type == "CORR" || type == "CORA" || type == "CORS" || type == "CORW";
}

StatusOr<std::vector<ChunkInfo>> ListChunks(std::string_view bytes, std::vector<ChunkInfo>* partial) {
  std::vector<ChunkInfo> chunks;
  auto fail = [&](Status s) -> Status {
    if (partial) *partial = chunks;
    return s;
  };
  ContainerHeader header;
  Status st = CheckFileHeader(bytes, &header);
  if (!st.ok()) return fail(st);
  size_t pos = kFileHeaderBytes;
  int32_t segment = -1;
  for (uint32_t index = 0;; ++index) {
    if (pos == bytes.size()) {
      return fail(InvalidData("truncated: the file ends at offset " + std::to_string(pos) + " without an END chunk"));
    }
    RawChunk c;
    st = NextChunk(bytes, pos, 0, index, &c);
    if (!st.ok()) return fail(st);
    pos += kChunkOverhead + c.payload.size();
    const uint32_t type = TypeOf(c.type);
    if (type == kChunkSegment) ++segment;
    ChunkInfo info;
    info.type = PrintableType(c.type);
    info.offset = c.offset;
    info.length = static_cast<uint32_t>(c.payload.size());
    info.crc_ok = c.stored_crc == c.computed_crc;
    info.known = IsKnownType(type);
    info.segment = (type == kChunkHead || type == kChunkTexture || type == kChunkExtraTexture ||
                    type == kChunkMaterials || type == kChunkFrameIndex || type == kChunkEnd)
                       ? -1
                       : segment;
    chunks.push_back(info);
    if (type == kChunkEnd) {
      if (pos != bytes.size()) {
        return fail(InvalidData(std::to_string(bytes.size() - pos) + " trailing byte(s) after the END chunk at offset " +
                                std::to_string(pos)));
      }
      return chunks;
    }
  }
}

bool Equal(const EncodedSequence& a, const EncodedSequence& b, std::string* difference) {
  Diff d(difference);
  const bool tex = a.texture.has_value() == b.texture.has_value();
  if (!tex) {
    if (difference) *difference = "texture";
    return false;
  }
  auto same_texture = [&d](const std::string& n, const EncodedTexture& x, const EncodedTexture& y) {
    return d.Field(n + ".file_name", x.file_name, y.file_name) && d.Field(n + ".media_type", x.media_type, y.media_type) &&
           d.Field(n + ".bytes", x.bytes, y.bytes);
  };
  auto same_material = [&d](const std::string& n, const EncodedMaterial& x, const EncodedMaterial& y) {
    return d.Field(n + ".name", x.name, y.name) && d.Field(n + ".texture", x.texture, y.texture);
  };
  if (a.texture && !same_texture("texture", *a.texture, *b.texture)) return false;
  if (!d.List("extra_textures", a.extra_textures, b.extra_textures, same_texture) ||
      !d.List("materials", a.materials, b.materials, same_material))
    return false;
  return d.Field("frame_count", a.frame_count, b.frame_count) && d.Field("fps", a.fps, b.fps) &&
         d.List("frame_names", a.frame_names, b.frame_names) &&
         d.Field("source_bytes", a.source_bytes, b.source_bytes) && d.Field("encoder", a.encoder, b.encoder) &&
         SameExtras(d, "extra_chunks", a.extra_chunks, b.extra_chunks) &&
         d.List("segments", a.segments, b.segments,
                [&d](const std::string& n, const EncodedSegment& x, const EncodedSegment& y) {
                  return SameSegment(d, n, x, y);
                });
}

}  // namespace amrg

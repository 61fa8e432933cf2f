// Bounded decoding of the BMSH chunk's Draco stream: see draco_guard.h.
//
// The layout read here is Draco's bitstream 2.2 (Draco's own spec,
// docs/spec in google/draco, and the 1.5.5 decoder it describes):
//   header:        "DRACO" major:UI8 minor:UI8 encoder_type:UI8 method:UI8 flags:UI16
//   sequential:    num_faces:VARUI num_points:VARUI connectivity...
//   edgebreaker:   traverser:UI8 num_encoded_vertices:VARUI num_faces:VARUI
//                  num_attribute_data:UI8 num_encoded_symbols:VARUI
//                  num_encoded_split_symbols:VARUI connectivity...
//   attributes:    num_decoders:UI8, per decoder (edgebreaker only)
//                  att_data_id:I8 decoder_type:UI8 traversal:UI8; then per
//                  decoder num_attributes:VARUI, per attribute type:UI8
//                  data_type:UI8 components:UI8 normalized:UI8 unique_id:VARUI,
//                  then one sequential decoder type:UI8 per attribute; then
//                  the values of each attribute: prediction method:I8
//                  [transform:I8] compressed:UI8 symbols... prediction data...
#include "draco_guard.h"

#include <string>

#include <draco/compression/attributes/mesh_attribute_indices_encoding_data.h>
#include <draco/compression/config/compression_shared.h>
#include <draco/compression/config/decoder_options.h>
#include <draco/compression/entropy/rans_symbol_decoder.h>
#include <draco/compression/mesh/mesh_edgebreaker_decoder.h>
#include <draco/compression/mesh/mesh_sequential_decoder.h>
#include <draco/core/decoder_buffer.h>
#include <draco/core/varint_decoding.h>

#include "amrg/container.h"

namespace amrg::internal {
namespace {

// Values of Draco's on-disk enums that amrg checks (compression_shared.h,
// geometry_attribute.h, draco_types.h).
constexpr uint8_t kDracoMeshType = 1;               // TRIANGULAR_MESH
constexpr uint8_t kTraverserStandard = 0;           // MESH_EDGEBREAKER_STANDARD_ENCODING
constexpr uint8_t kTraverserValence = 2;            // MESH_EDGEBREAKER_VALENCE_ENCODING
constexpr uint8_t kAttributePosition = 0, kAttributeColor = 2, kAttributeTexCoord = 3;
constexpr uint8_t kTypeUint8 = 2, kTypeFloat32 = 9;
constexpr uint8_t kSequentialInteger = 1, kSequentialQuantization = 2;
constexpr int8_t kPredictionTexCoordsDeprecated = 3, kPredictionTexCoordsPortable = 5;
constexpr uint8_t kSymbolCodingTagged = 0, kSymbolCodingRaw = 1;

// Reads Draco fields with Draco's own primitives (so that varints and
// integers mean what they mean to Draco), naming the field and its BMSH
// payload offset when one is missing.
class Cursor {
 public:
  Cursor(const draco::DecoderBuffer& buffer, const char* stream_start, uint64_t offset)
      : buffer_(buffer), start_(stream_start), offset_(offset) {}
  Cursor(std::string_view draco, uint64_t offset) : start_(draco.data()), offset_(offset) {
    buffer_.Init(draco.data(), draco.size(), DRACO_BITSTREAM_VERSION(2, 2));
  }

  uint64_t offset() const { return offset_ + static_cast<uint64_t>(buffer_.data_head() - start_); }
  uint64_t remaining() const { return static_cast<uint64_t>(buffer_.remaining_size()); }
  draco::DecoderBuffer* buffer() { return &buffer_; }

  template <typename T>
  Status Read(const char* what, T* v) {
    if (!buffer_.Decode(v)) return Truncated(what);
    return Status::Ok();
  }
  Status Varint(const char* what, uint32_t* v) {
    const uint64_t at = offset();
    if (!draco::DecodeVarint(v, &buffer_)) {
      return InvalidData("base mesh: Draco " + std::string(what) + " is not a 32-bit varint at payload offset " +
                         std::to_string(at));
    }
    return Status::Ok();
  }
  Status Skip(uint64_t n, const char* what) {
    if (n > remaining()) return Truncated(what);
    buffer_.Advance(static_cast<int64_t>(n));
    return Status::Ok();
  }
  Status Truncated(const char* what) const {
    return InvalidData("base mesh: truncated Draco stream: " + std::string(what) + " at payload offset " +
                       std::to_string(offset()));
  }
  // "base mesh: Draco <what> N at payload offset X exceeds <limit> L"
  Status Exceeds(const char* what, uint64_t value, uint64_t at, const std::string& limit, uint64_t bound) const {
    return InvalidData("base mesh: Draco " + std::string(what) + " " + std::to_string(value) +
                       " at payload offset " + std::to_string(at) + " exceeds " + limit + " " +
                       std::to_string(bound));
  }

 private:
  draco::DecoderBuffer buffer_;
  const char* start_;
  uint64_t offset_;
};

std::string Hex(uint32_t v) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  for (int i = 12; i >= 0; i -= 4) s += digits[(v >> i) & 0xF];
  return s;
}

// A count read at `at` against what a stream of `stream_bytes` may declare.
Status CheckDensity(const Cursor& c, const char* what, uint64_t value, uint64_t at, uint64_t stream_bytes) {
  const uint64_t by_size = MaxDracoTriangles(stream_bytes);
  if (value > by_size) {
    return c.Exceeds(what, value, at,
                     "what a Draco stream of " + std::to_string(stream_bytes) + " bytes may declare (" +
                         std::to_string(kMaxTrianglesPerDracoByte) + " per byte + " +
                         std::to_string(kMinTriangleAllowance) + ", docs/FORMAT.md §Limits):",
                     by_size);
  }
  return Status::Ok();
}

// Skips one DecodeSymbols stream of `num_values` values in `components`-
// wide groups (Draco's symbol_decoding.cc), decoding only what locates its
// end: the tags of a tagged stream.
Status SkipSymbols(Cursor* c, uint32_t num_values, int components) {
  if (num_values == 0) return Status::Ok();
  uint8_t scheme = 0;
  AMRG_RETURN_IF_ERROR(c->Read("symbol coding scheme", &scheme));
  if (scheme == kSymbolCodingTagged) {
    draco::RAnsSymbolDecoder<5> tags;
    if (!tags.Create(c->buffer()) || !tags.StartDecoding(c->buffer()) || tags.num_symbols() == 0) {
      return InvalidData("base mesh: Draco tagged symbols are malformed at payload offset " +
                         std::to_string(c->offset()));
    }
    c->buffer()->StartBitDecoding(false, nullptr);
    for (uint32_t i = 0; i < num_values; i += static_cast<uint32_t>(components)) {
      const uint32_t bits = tags.DecodeSymbol();
      for (int j = 0; j < components; ++j) {
        uint32_t value;
        if (!c->buffer()->DecodeLeastSignificantBits32(bits, &value)) return c->Truncated("tagged symbol bits");
      }
    }
    tags.EndDecoding();
    c->buffer()->EndBitDecoding();
    return Status::Ok();
  }
  if (scheme != kSymbolCodingRaw) {
    return InvalidData("base mesh: Draco symbol coding scheme " + std::to_string(scheme) +
                       " is neither tagged nor raw at payload offset " + std::to_string(c->offset() - 1));
  }
  uint8_t max_bit_length = 0;
  AMRG_RETURN_IF_ERROR(c->Read("raw symbols bit length", &max_bit_length));
  if (max_bit_length < 1 || max_bit_length > 18) {
    return InvalidData("base mesh: Draco raw symbol bit length " + std::to_string(max_bit_length) +
                       " out of 1..18 at payload offset " + std::to_string(c->offset() - 1));
  }
  // The probability table (rans_symbol_decoder.h): one byte per symbol, two
  // low bits = extra bytes, or 3 = a run of (byte >> 2) + 1 zero entries.
  uint32_t num_symbols = 0;
  AMRG_RETURN_IF_ERROR(c->Varint("symbol count", &num_symbols));
  if (num_symbols == 0) return InvalidData("base mesh: Draco raw symbols with an empty alphabet");
  for (uint32_t i = 0; i < num_symbols; ++i) {
    uint8_t token = 0;
    AMRG_RETURN_IF_ERROR(c->Read("symbol probability", &token));
    if ((token & 3) == 3) {
      i += token >> 2;
    } else {
      AMRG_RETURN_IF_ERROR(c->Skip(token & 3, "symbol probability"));
    }
  }
  uint64_t bytes_encoded = 0;
  if (!draco::DecodeVarint(&bytes_encoded, c->buffer())) return c->Truncated("symbol data size");
  return c->Skip(bytes_encoded, "symbol data");
}

// The in-decoder checks, shared by both decoder subclasses.
class Guard {
 public:
  Guard(std::string_view draco, uint64_t offset, const DracoStreamHeader& header, const DracoExpectation& expect,
        draco::DecoderBuffer* buffer)
      : draco_(draco), offset_(offset), header_(header), expect_(expect), buffer_(buffer) {}

  const Status& error() const { return error_; }

  // At the start of the attribute section: the descriptors, before Draco
  // creates an attribute.
  bool CheckAttributes() {
    error_ = CheckAttributeSection();
    return Stop();
  }

  // When Draco creates the prediction scheme of attribute `att_id` (the
  // method and transform bytes just read), before it decodes the values.
  void CheckPrediction(int att_id, const draco::MeshAttributeIndicesEncodingData* data) {
    if (!error_.ok() || data == nullptr || buffer_->data_head() - draco_.data() < 2) return;
    const int8_t method = static_cast<int8_t>(buffer_->data_head()[-2]);
    if (method == kPredictionTexCoordsDeprecated) {
      error_ = InvalidData("base mesh: Draco attribute " + std::to_string(att_id) +
                           " uses the deprecated tex-coord prediction (not in bitstream 2.2 streams)");
    } else if (method == kPredictionTexCoordsPortable && att_id == tex_coord_id_ && !tex_coord_checked_) {
      tex_coord_checked_ = true;
      error_ = CheckOrientations(static_cast<uint32_t>(data->num_values));
    }
    Stop();
  }

 private:
  // With an error, leaves Draco nothing more to read, so that it fails at its
  // next read; returns whether to go on.
  bool Stop() {
    if (error_.ok()) return true;
    buffer_->Init(buffer_->data_head(), 0);
    return false;
  }

  Status CheckAttributeSection() {
    Cursor c(*buffer_, draco_.data(), offset_);
    uint8_t decoders = 0;
    const uint64_t at = c.offset();
    AMRG_RETURN_IF_ERROR(c.Read("attribute decoder count", &decoders));
    const int allowed = 1 + (expect_.uvs ? 1 : 0) + (expect_.colors ? 1 : 0);
    if (decoders < 1 || decoders > allowed) {
      return c.Exceeds("attribute decoder count", decoders, at, "the attributes the BMSH flags allow,", allowed);
    }
    if (header_.method == DracoMethod::kEdgebreaker) {
      AMRG_RETURN_IF_ERROR(c.Skip(3u * decoders, "attribute decoder identifiers"));
    }
    int attributes = 0, positions = 0, tex_coords = 0, colors = 0;
    for (int d = 0; d < decoders; ++d) {
      uint32_t count = 0;
      const uint64_t count_at = c.offset();
      AMRG_RETURN_IF_ERROR(c.Varint("attribute count", &count));
      if (count < 1 || count > static_cast<uint32_t>(allowed - attributes)) {
        return c.Exceeds("attribute count", count, count_at, "the attributes the BMSH flags allow,", allowed);
      }
      for (uint32_t a = 0; a < count; ++a, ++attributes) {
        uint8_t type = 0, data_type = 0, components = 0, normalized = 0;
        const uint64_t att_at = c.offset();
        AMRG_RETURN_IF_ERROR(c.Read("attribute type", &type));
        AMRG_RETURN_IF_ERROR(c.Read("attribute data type", &data_type));
        AMRG_RETURN_IF_ERROR(c.Read("attribute components", &components));
        AMRG_RETURN_IF_ERROR(c.Read("attribute normalized flag", &normalized));
        uint32_t unique_id = 0;
        AMRG_RETURN_IF_ERROR(c.Varint("attribute unique id", &unique_id));
        const bool ok = (type == kAttributePosition && data_type == kTypeFloat32 && components == 3) ||
                        (type == kAttributeTexCoord && expect_.uvs && data_type == kTypeFloat32 && components == 2) ||
                        (type == kAttributeColor && expect_.colors && data_type == kTypeUint8 && components == 3);
        if (!ok) {
          return InvalidData("base mesh: Draco attribute " + std::to_string(attributes) + " at payload offset " +
                             std::to_string(att_at) + " (type " + std::to_string(type) + ", data type " +
                             std::to_string(data_type) + " x " + std::to_string(components) +
                             ") is not one the BMSH flags allow (float32 x 3 POSITION" +
                             (expect_.uvs ? ", float32 x 2 TEX_COORD" : "") +
                             (expect_.colors ? ", uint8 x 3 COLOR" : "") + ")");
        }
        if (type == kAttributeTexCoord) tex_coord_id_ = attributes;
        positions += type == kAttributePosition;
        tex_coords += type == kAttributeTexCoord;
        colors += type == kAttributeColor;
      }
      for (uint32_t a = 0; a < count; ++a) {
        uint8_t sequential = 0;
        AMRG_RETURN_IF_ERROR(c.Read("attribute decoder type", &sequential));
        if (sequential != kSequentialInteger && sequential != kSequentialQuantization) {
          return InvalidData("base mesh: Draco attribute decoder type " + std::to_string(sequential) +
                             " at payload offset " + std::to_string(c.offset() - 1) +
                             " is neither integer nor quantization");
        }
      }
    }
    if (positions != 1 || tex_coords > 1 || colors > 1) {
      return InvalidData("base mesh: Draco stream declares " + std::to_string(positions) + " POSITION, " +
                         std::to_string(tex_coords) + " TEX_COORD and " + std::to_string(colors) +
                         " COLOR attributes (one POSITION, at most one of the others)");
    }
    return Status::Ok();
  }

  // Tex-coord prediction data follows the values: the orientation count
  // there, which Draco resizes to, is at most one per value.
  Status CheckOrientations(uint32_t entries) {
    if (entries > 3ull * header_.faces) {
      return InvalidData("base mesh: Draco TEX_COORD has " + std::to_string(entries) + " values for " +
                         std::to_string(header_.faces) + " faces");
    }
    Cursor c(*buffer_, draco_.data(), offset_);
    uint8_t compressed = 0;
    AMRG_RETURN_IF_ERROR(c.Read("TEX_COORD compressed flag", &compressed));
    if (compressed > 0) {
      AMRG_RETURN_IF_ERROR(SkipSymbols(&c, 2 * entries, 2));
    } else {
      uint8_t bytes = 0;
      AMRG_RETURN_IF_ERROR(c.Read("TEX_COORD value size", &bytes));
      AMRG_RETURN_IF_ERROR(c.Skip(2ull * entries * bytes, "TEX_COORD values"));
    }
    const uint64_t at = c.offset();
    int32_t orientations = 0;
    AMRG_RETURN_IF_ERROR(c.Read("tex-coord orientation count", &orientations));
    if (orientations < 0 || static_cast<uint32_t>(orientations) > entries) {
      return c.Exceeds("tex-coord orientation count", static_cast<uint32_t>(orientations), at,
                       "the TEX_COORD value count", entries);
    }
    return Status::Ok();
  }

  std::string_view draco_;
  uint64_t offset_;
  DracoStreamHeader header_;
  DracoExpectation expect_;
  draco::DecoderBuffer* buffer_;
  Status error_ = Status::Ok();
  int tex_coord_id_ = -1;
  bool tex_coord_checked_ = false;
};

// Draco's decoder of `Base`'s method with the two hooks. Everything else is
// Draco's own code, so an accepted stream decodes as Draco decodes it.
template <class Base>
class GuardedDecoder : public Base {
 public:
  explicit GuardedDecoder(Guard* guard) : guard_(guard) {}

 protected:
  bool DecodePointAttributes() override { return guard_->CheckAttributes() && Base::DecodePointAttributes(); }
  const draco::MeshAttributeIndicesEncodingData* GetAttributeEncodingData(int att_id) const override {
    const draco::MeshAttributeIndicesEncodingData* data = Base::GetAttributeEncodingData(att_id);
    guard_->CheckPrediction(att_id, data);
    return data;
  }

 private:
  Guard* guard_;
};

}  // namespace

uint64_t MaxDracoTriangles(uint64_t bytes) { return kMaxTrianglesPerDracoByte * bytes + kMinTriangleAllowance; }

Status CheckBaseMeshBudget(uint64_t vertices, uint64_t triangles, uint64_t estimated_bytes, const DecodeBudget& budget) {
  auto over = [](const char* what, uint64_t value, const char* field, uint64_t limit) {
    return ResourceExhausted("base mesh: " + std::to_string(value) + " " + what + " exceed the decode budget's " +
                             field + " " + std::to_string(limit));
  };
  if (vertices > budget.max_vertices) return over("vertices", vertices, "max_vertices", budget.max_vertices);
  if (triangles > budget.max_triangles) return over("triangles", triangles, "max_triangles", budget.max_triangles);
  if (estimated_bytes > budget.max_memory_bytes) {
    return over("bytes (estimated decode memory)", estimated_bytes, "max_memory_bytes", budget.max_memory_bytes);
  }
  return Status::Ok();
}

StatusOr<DracoStreamHeader> CheckDracoHeader(std::string_view draco, uint64_t offset,
                                             const DracoExpectation& expect) {
  Cursor c(draco, offset);
  char magic[5];
  if (!c.buffer()->Decode(magic, 5) || std::string_view(magic, 5) != "DRACO") {
    return InvalidData("base mesh: no Draco stream (\"DRACO\") at payload offset " + std::to_string(offset));
  }
  uint8_t major = 0, minor = 0, type = 0, method = 0;
  uint16_t flags = 0;
  AMRG_RETURN_IF_ERROR(c.Read("major version", &major));
  AMRG_RETURN_IF_ERROR(c.Read("minor version", &minor));
  if (major != 2 || minor != 2) {
    return InvalidData("base mesh: Draco bitstream " + std::to_string(major) + "." + std::to_string(minor) +
                       " at payload offset " + std::to_string(offset + 5) + " (BMSH holds bitstream 2.2)");
  }
  AMRG_RETURN_IF_ERROR(c.Read("encoder type", &type));
  if (type != kDracoMeshType) return InvalidData("base mesh: not a Draco triangle mesh stream");
  AMRG_RETURN_IF_ERROR(c.Read("method", &method));
  AMRG_RETURN_IF_ERROR(c.Read("flags", &flags));
  if (flags != 0) {
    return InvalidData("base mesh: Draco flags " + Hex(flags) + " at payload offset " + std::to_string(c.offset() - 2) +
                       " (BMSH streams carry no metadata: 0)");
  }
  const uint64_t bytes = draco.size();
  DracoStreamHeader h;
  if (method == static_cast<uint8_t>(DracoMethod::kSequential)) {
    h.method = DracoMethod::kSequential;
    const uint64_t faces_at = c.offset();
    AMRG_RETURN_IF_ERROR(c.Varint("face count", &h.faces));
    const uint64_t points_at = c.offset();
    AMRG_RETURN_IF_ERROR(c.Varint("point count", &h.points));
    AMRG_RETURN_IF_ERROR(CheckDensity(c, "face count", h.faces, faces_at, bytes));
    AMRG_RETURN_IF_ERROR(CheckDensity(c, "point count", h.points, points_at, bytes));
    if (h.points != expect.vertex_count) {
      return InvalidData("base mesh: Draco point count " + std::to_string(h.points) + " at payload offset " +
                         std::to_string(points_at) + " is not the BMSH vertex count " +
                         std::to_string(expect.vertex_count));
    }
    if (h.faces != expect.triangle_count) {
      return InvalidData("base mesh: Draco face count " + std::to_string(h.faces) + " at payload offset " +
                         std::to_string(faces_at) + " is not the BMSH triangle count " +
                         std::to_string(expect.triangle_count));
    }
    return h;
  }
  if (method != static_cast<uint8_t>(DracoMethod::kEdgebreaker)) {
    return InvalidData("base mesh: Draco method " + std::to_string(method) + " at payload offset " +
                       std::to_string(c.offset() - 3) + " is neither sequential (0) nor edgebreaker (1)");
  }
  h.method = DracoMethod::kEdgebreaker;
  uint8_t traverser = 0, attribute_data = 0;
  AMRG_RETURN_IF_ERROR(c.Read("edgebreaker traverser", &traverser));
  if (traverser != kTraverserStandard && traverser != kTraverserValence) {
    return InvalidData("base mesh: Draco edgebreaker traverser " + std::to_string(traverser) +
                       " at payload offset " + std::to_string(c.offset() - 1) + " is neither standard (0) nor valence (2)");
  }
  uint32_t vertices = 0, symbols = 0, split_symbols = 0;
  const uint64_t vertices_at = c.offset();
  AMRG_RETURN_IF_ERROR(c.Varint("encoded vertex count", &vertices));
  const uint64_t faces_at = c.offset();
  AMRG_RETURN_IF_ERROR(c.Varint("face count", &h.faces));
  AMRG_RETURN_IF_ERROR(CheckDensity(c, "face count", h.faces, faces_at, bytes));
  if (h.faces != expect.triangle_count) {
    return InvalidData("base mesh: Draco face count " + std::to_string(h.faces) + " at payload offset " +
                       std::to_string(faces_at) + " is not the BMSH triangle count " +
                       std::to_string(expect.triangle_count));
  }
  if (vertices > 3ull * h.faces) {
    return c.Exceeds("encoded vertex count", vertices, vertices_at, "3 x the face count", 3ull * h.faces);
  }
  const uint64_t data_at = c.offset();
  AMRG_RETURN_IF_ERROR(c.Read("attribute data count", &attribute_data));
  const uint64_t allowed = (expect.uvs ? 1 : 0) + (expect.colors ? 1 : 0);
  if (attribute_data > allowed) {
    return c.Exceeds("attribute data count", attribute_data, data_at, "the attributes the BMSH flags allow,", allowed);
  }
  const uint64_t symbols_at = c.offset();
  AMRG_RETURN_IF_ERROR(c.Varint("symbol count", &symbols));
  if (symbols > h.faces) return c.Exceeds("symbol count", symbols, symbols_at, "the face count", h.faces);
  const uint64_t split_at = c.offset();
  AMRG_RETURN_IF_ERROR(c.Varint("split symbol count", &split_symbols));
  if (split_symbols > symbols) {
    return c.Exceeds("split symbol count", split_symbols, split_at, "the symbol count", symbols);
  }
  h.points = vertices + split_symbols;
  return h;
}

StatusOr<std::unique_ptr<draco::Mesh>> DecodeDracoBounded(std::string_view draco, uint64_t offset,
                                                          const DracoStreamHeader& header,
                                                          const DracoExpectation& expect) {
  draco::DecoderBuffer buffer;
  buffer.Init(draco.data(), draco.size());
  Guard guard(draco, offset, header, expect, &buffer);
  draco::DecoderOptions options;
  auto mesh = std::make_unique<draco::Mesh>();
  draco::Status status;
  if (header.method == DracoMethod::kSequential) {
    GuardedDecoder<draco::MeshSequentialDecoder> decoder(&guard);
    status = decoder.Decode(options, &buffer, mesh.get());
  } else {
    GuardedDecoder<draco::MeshEdgebreakerDecoder> decoder(&guard);
    status = decoder.Decode(options, &buffer, mesh.get());
  }
  if (!guard.error().ok()) return guard.error();
  if (!status.ok()) return InvalidData(std::string("base mesh: Draco decoder: ") + status.error_msg());
  return mesh;
}

}  // namespace amrg::internal

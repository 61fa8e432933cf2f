// Stage 7: the .amrg container and the coders of its parts.
//
// The in-memory contract between the encoder and the decoder is the plain
// struct EncodedSequence (encoded_sequence.h, with the canonical values the
// encoder must work with): the encoder fills it, WriteContainer turns it
// into bytes, ReadContainer turns bytes back into an identical struct (every
// field bit-exact). docs/FORMAT.md specifies the bytes.
//
// Safety: ReadContainer and every Decode* function are safe on untrusted
// input: they return an error (never crash, never allocate more than the
// limits in docs/FORMAT.md §"Limits") on any truncated or corrupted input.
// Writers validate their input against the same limits, so a file written
// by WriteContainer is always accepted by ReadContainer.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/mesh.h"
#include "amrg/status.h"
#include "amrg/types.h"

namespace amrg {

// ---------------------------------------------------------------------------
// Container.
// ---------------------------------------------------------------------------

struct ContainerOptions {
  // Re-read the written bytes and compare with the input (costs one decode).
  bool verify = false;
};

// Serialises `sequence`. Fails (InvalidArgument, naming the field) on input
// the reader would reject: a count over its limit, inconsistent sizes,
// segments not covering the frames in order, a bad name, a base mesh that
// was not encoded, an extra chunk with a known or malformed type.
StatusOr<std::string> WriteContainer(const EncodedSequence& sequence,
                                     const ContainerOptions& options = {});

// Joining files without decoding their segments again (join.h). The file
// of `header` (its `segments` ignored; validated as WriteContainer does)
// with `segment_count` segments whose chunks are `segment_chunks`, as
// CopySegmentChunks appends them; the caller guarantees that they cover
// header.frame_count frames in order.
StatusOr<std::string> WriteContainerWithSegmentChunks(const EncodedSequence& header, uint32_t segment_count,
                                                      std::string_view segment_chunks);
// One segment's chunks exactly as WriteContainer writes them, for a writer
// that emits each segment when it is made (then WriteContainerWithSegmentChunks):
// `index` is its segment index, `first_frame` where the segments before it
// end, `has_materials` whether the sequence has materials. Checked as
// WriteContainer checks a segment.
StatusOr<std::string> WriteSegmentChunks(const EncodedSegment& segment, uint32_t index, uint64_t first_frame,
                                         bool has_materials);
// Writes an .amrg file a segment at a time, for a writer whose memory must
// not grow with the sequence: each segment's chunks (WriteSegmentChunks) go
// to an unnamed spill file beside `path` when it is added (the system
// deletes it however the process ends); Finish writes the header, the
// segments, FIDX and END to `path` atomically (WriteFileAtomic's rules).
// The bytes are WriteContainer's for the same sequence.
class ContainerFileWriter {
 public:
  static StatusOr<std::unique_ptr<ContainerFileWriter>> Create(const std::string& path);
  ~ContainerFileWriter();
  ContainerFileWriter(const ContainerFileWriter&) = delete;
  ContainerFileWriter& operator=(const ContainerFileWriter&) = delete;
  // The next segment, in order; `has_materials`: the sequence has MATL.
  // Returns its chunks' bytes as written (for a caller that counts them).
  StatusOr<std::string> Add(const EncodedSegment& segment, bool has_materials);
  // `header` is the sequence without its segments (`segments` ignored).
  // Returns the file's size.
  StatusOr<uint64_t> Finish(const EncodedSequence& header);

 private:
  ContainerFileWriter() = default;
  std::string path_;
  std::FILE* spill_ = nullptr;
  std::vector<std::pair<uint32_t, uint64_t>> segments_;  // frame count, bytes
  uint64_t next_frame_ = 0;
};

// Appends to `out` every chunk of every segment of `file` (a file
// ReadContainer accepts), in order and verbatim, but for the SEGM chunks:
// written anew with the segment index counted from `first_segment` and the
// first frame + `frame_shift`. Returns the number of segments.
StatusOr<uint32_t> CopySegmentChunks(std::string_view file, uint32_t first_segment, uint32_t frame_shift,
                                     std::string* out);

// What a reader of untrusted files is willing to spend on one file
// (docs/HOSTILE_INPUT.md "Decode budget"). Every count is checked against it
// before anything is allocated for it; exceeding one is an error
// (kResourceExhausted) naming the limit and the budget field that raises it.
// The defaults suit a viewer; DecodeBudget::FormatLimits() accepts every
// file docs/FORMAT.md §Limits allows.
struct DecodeBudget {
  uint64_t max_vertices = 1u << 22;    // per base mesh (4 M)
  uint64_t max_triangles = 1u << 23;   // per base mesh (8 M)
  uint64_t max_frames = 1u << 18;      // per sequence (262 144: 2.4 h at 30 fps)
  // Estimated peak memory of ReadContainer: the decoded sequence (base meshes,
  // tracks, bindings, corrections) plus the Draco decoder's working set of
  // the base mesh being decoded (EstimateBaseMeshDecodeBytes).
  uint64_t max_memory_bytes = 1ull << 30;  // 1 GiB

  static DecodeBudget FormatLimits();
};

// Estimated peak bytes of decoding one base mesh of these counts (Draco's
// working set and the decoded Frame), as DecodeBudget::max_memory_bytes counts it.
uint64_t EstimateBaseMeshDecodeBytes(uint64_t vertices, uint64_t triangles, uint64_t uvs);

// Parses a whole .amrg file. Errors: kUnsupported for another major version,
// kInvalidData for anything malformed, kResourceExhausted for a file beyond
// `budget`; one line naming chunk type, chunk index and byte offset.
StatusOr<EncodedSequence> ReadContainer(std::string_view bytes, const DecodeBudget& budget = {});

struct ContainerHeader {
  uint8_t format_major = 0;
  uint8_t format_minor = 0;
};
// Reads and checks the 12-byte file header only.
StatusOr<ContainerHeader> ReadContainerHeader(std::string_view bytes);

struct ChunkInfo {
  std::string type;       // 4 characters (non-printable bytes shown as '?')
  uint64_t offset = 0;    // offset of the chunk's type field
  uint32_t length = 0;    // payload length
  bool crc_ok = false;
  bool known = false;     // a type this library interprets
  int32_t segment = -1;   // segment index the chunk belongs to, -1 = sequence level
};
// Whether a chunk type holds a segment's corrections (CORR, CORA, CORS, CORW).
bool IsCorrectionsChunk(std::string_view type);

// The chunk framing only (no payload is interpreted): header checked, then
// every chunk up to END. CRC mismatches are reported in crc_ok, not as
// errors; a chunk running past the end of the file is an error.
// On an error, `partial` (if given) receives the chunks listed before it.
StatusOr<std::vector<ChunkInfo>> ListChunks(std::string_view bytes,
                                            std::vector<ChunkInfo>* partial = nullptr);

// Field-by-field, bit-exact comparison (doubles compared by value, NaN never
// equal). On a difference, `difference` (if given) names the first differing
// field, e.g. "segments[0].tracks.positions[17]".
bool Equal(const EncodedSequence& a, const EncodedSequence& b, std::string* difference = nullptr);

// ---------------------------------------------------------------------------
// Part coders (the payloads of single chunks).
// ---------------------------------------------------------------------------

// Base mesh (BMSH payload): Draco edgebreaker with POSITION, TEX_COORD and
// COLOR attributes. Triangles referencing no vertex twice are kept; Draco
// drops unreferenced vertices and splits non-manifold vertices.
StatusOr<std::string> EncodeBaseMesh(const Frame& mesh, const BaseMeshOptions& options = {});
// Decodes a BMSH payload into the canonical base mesh: one position per
// Draco position value (welded across UV seams), per-corner UVs, per-vertex
// colours; texture_path and material_name are empty.
StatusOr<Frame> DecodeBaseMesh(std::string_view bytes, const DecodeBudget& budget = {});
// Bytes the per-vertex colours take in a BMSH payload (0 without colours):
// the decoded mesh re-encoded with the payload's quantisation, with and
// without its COLOR attribute. An estimate for reports (Draco codes all
// attributes in one stream); costs one decode and two encodes.
StatusOr<size_t> EstimateBaseMeshColorBytes(std::string_view bytes);
// EncodeBaseMesh, then DecodeBaseMesh of its own bytes (and, for an
// exact-layout mesh with UVs, EncodeCornerUvs + DecodeCornerUvs).
StatusOr<EncodedBaseMesh> EncodeBaseMeshCanonical(const Frame& mesh,
                                                  const BaseMeshOptions& options = {});

// Corner UVs (CUVS payload) of an exact-layout base mesh: the UV values and
// each triangle's corner UV indices, exactly in their order. Values are
// quantised to uv_bits over their bounding box; corner indices are coded
// against the base mesh's `triangles` (a vertex mostly keeps its UV), which
// the decoder must pass the same.
StatusOr<std::string> EncodeCornerUvs(const std::vector<Vec2>& uvs, const std::vector<Triangle>& uv_triangles,
                                      const std::vector<Triangle>& triangles, int uv_bits);
Status DecodeCornerUvs(std::string_view bytes, const std::vector<Triangle>& triangles, std::vector<Vec2>* uvs,
                       std::vector<Triangle>* uv_triangles);

// Per-triangle material indices (FMAT payload) of a base mesh of
// `triangle_count` triangles; every index < material_count (2..kMaxMaterials).
// Runs of equal indices cost a fraction of a bit per triangle.
StatusOr<std::string> EncodeFaceMaterials(const std::vector<uint32_t>& triangle_materials, uint32_t material_count);
StatusOr<std::vector<uint32_t>> DecodeFaceMaterials(std::string_view bytes, size_t triangle_count,
                                                    uint32_t material_count);

// Vertex corrections (CORR or CORA payload, by corrections.coding). The
// contexts of the coder use the base mesh's `triangles` (a vertex's
// neighbours), which the decoder must pass the same. `frame_bytes`, if
// given, receives each frame's share of the payload.
StatusOr<std::string> EncodeVertexCorrections(const VertexCorrections& corrections,
                                              const std::vector<Triangle>& triangles,
                                              std::vector<size_t>* frame_bytes = nullptr);
// The payload of a segment's corrections chunk: CORR or CORA
// (EncodeVertexCorrections over the base mesh's triangles), or with
// subdivision_levels > 0 CORS (the levels, then CORA's payload over the
// subdivided mesh's triangles), or with welded_corrections CORW (the same
// as CORS, levels 0 allowed). `frame_bytes` as above.
StatusOr<std::string> EncodeSegmentCorrections(const EncodedSegment& segment,
                                               std::vector<size_t>* frame_bytes = nullptr);
StatusOr<VertexCorrections> DecodeVertexCorrections(std::string_view bytes, const std::vector<Triangle>& triangles,
                                                    CorrectionCoding coding);
// The encoder's quantiser (closed loop: the values are final when it
// returns). Appends one frame to `corrections` (frame_count grows by one):
// `target` is each vertex's residual in units of `steps` (a non-finite one
// takes its prediction). Let h = max(slack, 1/2) steps.
// - kPerComponent: a value keeps its prediction while that is within `slack`
//   steps of the target, and is the target rounded otherwise, so every
//   component is within h of its target.
// - kPerVertex: the vertex keeps its predictions while its whole error
//   (|value − target| in absolute units, the three components together) is
//   within the radius of that box's corner, |h · (tangent, tangent,
//   normal)|; otherwise its components farthest from their targets are
//   rounded, one at a time, until it is. The bound on the vertex is the same
//   as kPerComponent's; the components share it, so more values keep their
//   predictions (the cheapest value).
// Both prediction modes are tried; the smaller stream is kept.
enum class QuantiserSlack { kPerComponent, kPerVertex };
Status AppendQuantizedFrame(VertexCorrections* corrections, const std::vector<Triangle>& triangles,
                            const CorrectionSteps& steps, const std::vector<std::array<double, 3>>& target,
                            double slack, QuantiserSlack shape = QuantiserSlack::kPerComponent);

// 1e-4 × diagonal (0.01 % of the bounding-box diagonal); 1e-6 if diagonal ≤ 0.
double DefaultTrackStep(double bbox_diagonal);

// Tracks (TRCK payload): positions quantised with tracks.step, predicted
// from earlier frames (and from an earlier node's motion), residuals
// arithmetic-coded; rotations as smallest-three with tracks.rotation_bits.
StatusOr<std::string> EncodeTracks(const NodeTracks& tracks);
StatusOr<NodeTracks> DecodeTracks(std::string_view bytes);
// What the decoder will return for `tracks`: DecodeTracks(EncodeTracks()).
// Positions within step/2 per coordinate; rotations normalised, sign chosen
// with the largest component ≥ 0.
StatusOr<NodeTracks> QuantizeTracks(const NodeTracks& tracks);

// Graph description (GRPH payload).
StatusOr<std::string> EncodeGraph(const GraphDescription& graph);
StatusOr<GraphDescription> DecodeGraph(std::string_view bytes);

// Skin parameters (SKNP payload).
StatusOr<std::string> EncodeSkinParameters(const SkinParameters& parameters);
StatusOr<SkinParameters> DecodeSkinParameters(std::string_view bytes);

// Skin binding (SKIN payload). `node_count` bounds the node indices.
StatusOr<std::string> EncodeSkinBinding(const SkinBinding& binding, uint32_t node_count);
StatusOr<SkinBinding> DecodeSkinBinding(std::string_view bytes, uint32_t node_count);

}  // namespace amrg

// Stage 7: the .amrg container and the coders of its parts.
//
// The in-memory contract between the encoder and the decoder is the plain
// struct EncodedSequence below: the encoder fills it, WriteContainer turns it
// into bytes, ReadContainer turns bytes back into an identical struct (every
// field bit-exact, see "Canonical values" below). docs/FORMAT.md specifies the
// bytes.
//
// Canonical values. Some parts are lossy (the base mesh is quantised by
// Draco, track positions and rotations are quantised). The encoder must work
// with what the decoder will see, so that both sides agree bit-exactly:
// - Base mesh: call EncodeBaseMeshCanonical(source) and use its `.mesh` (the
//   decode of its own bytes) for binding, graph and residuals. Draco reorders
//   vertices; the canonical mesh's vertex order is the one every later stage
//   (binding, vertex_node, decoder output) refers to.
// - Tracks: call QuantizeTracks(tracks) and use its result; writing it is
//   then lossless.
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

#include "amrg/mesh.h"
#include "amrg/status.h"
#include "amrg/track_status.h"
#include "amrg/types.h"

namespace amrg {

// ---------------------------------------------------------------------------
// Limits on every count read from a file (docs/FORMAT.md §"Limits").
// ---------------------------------------------------------------------------
struct ContainerLimits {
  static constexpr uint32_t kMaxFrames = 1u << 20;             // per sequence
  static constexpr uint32_t kMaxSegments = 1u << 20;           // per sequence
  static constexpr uint32_t kMaxVertices = 1u << 24;           // per base mesh
  static constexpr uint32_t kMaxTriangles = 1u << 25;          // per base mesh
  static constexpr uint32_t kMaxUvs = 1u << 25;                // per base mesh
  static constexpr uint32_t kMaxNodes = 1u << 16;              // per segment
  static constexpr uint32_t kMaxNodeFrames = 1u << 22;         // nodes × frames, per segment
  static constexpr uint32_t kMaxCorrectionVertexFrames = 1u << 25;  // vertices × frames, per segment
  static constexpr uint32_t kMaxLowerNeighbors = 1024;         // per node
  static constexpr uint32_t kMaxLevel = 30;                    // Reeb graph level
  static constexpr uint32_t kMaxNameBytes = 255;               // frame / texture file name
  static constexpr uint32_t kMaxTextBytes = 255;               // encoder string, media type
  static constexpr uint64_t kMaxTextureBytes = 1ull << 30;     // texture file
  static constexpr uint64_t kMaxChunkBytes = (1ull << 31) - 1; // one chunk payload
  static constexpr uint32_t kMaxExtraChunks = 1024;            // unknown chunks kept per scope
  static constexpr uint32_t kMaxMaterials = 1024;              // per sequence (MATL)
  static constexpr int kMaxQuantizedCoordinate = 1 << 30;      // |position / step|
};

// ---------------------------------------------------------------------------
// Data model (plain structs).
// ---------------------------------------------------------------------------

// The texture image as given (or transcoded by the encoder).
struct EncodedTexture {
  std::string file_name;   // base name to write it under, e.g. "tex_Image_0.jpg"
  std::string media_type;  // e.g. "image/jpeg"; may be empty
  std::string bytes;       // the image file's bytes
};

// One material of a sequence with several (the MATL chunk).
struct EncodedMaterial {
  std::string name;  // as in the input's MTL: 1..255 bytes, no control characters
  // The material's texture: 0 = EncodedSequence::texture (TEXR), k ≥ 1 =
  // extra_textures[k - 1] (the k-th TEXA chunk); kInvalidIndex = none.
  uint32_t texture = kInvalidIndex;
};

// Draco base mesh options. Quantisation is over the mesh's bounding box:
// the position step is (largest bbox side) / (2^position_bits - 1).
struct BaseMeshOptions {
  int position_bits = 14;   // 1..30
  int uv_bits = 12;         // 1..30
  bool keep_uvs = true;     // encode the frame's UVs (when it has them)
  bool keep_colors = true;  // encode the frame's per-vertex colours (when it has them)
  // Draco encoding speed 0 (smallest) .. 5. Speeds 6..10 are refused: Draco
  // then stores one position per UV-seam corner, which would tear the mesh.
  int encoding_speed = 0;
  // Keep the mesh's own layout: its vertices and faces in its order (degenerate
  // faces included), UVs per corner as given (in the CUVS stream). amrg's
  // own-layout stream (format 1.4; Draco's sequential coding before),
  // larger than edgebreaker; for consistent-connectivity segments, whose
  // decoded frames must replace the input frames vertex for vertex.
  bool exact_layout = false;
};

// A base mesh as stored: the BMSH chunk payload and its decode.
struct EncodedBaseMesh {
  std::string bytes;  // EncodeBaseMesh output; written verbatim
  // CUVS payload (exact-layout meshes with UVs), written verbatim; empty
  // otherwise. Its UVs are the canonical mesh's.
  std::string corner_uvs;
  // FMAT payload (EncodeFaceMaterials of mesh.triangle_materials), written
  // verbatim; empty when every triangle has material 0.
  std::string face_materials;
  // DecodeBaseMesh(bytes) (+ DecodeCornerUvs, + DecodeFaceMaterials): the
  // canonical base mesh. Its `materials` stay empty (they are the sequence's).
  Frame mesh;
};

// One node of the segment's base graph, as the decoder needs it.
struct GraphNode {
  uint8_t level = 0;        // resolution level r of the multiresolution graph (0 = coarsest)
  uint32_t interval = 0;    // μ interval index at that level, < 2^level
  uint32_t parent = kInvalidIndex;  // node index of the parent at level r-1, or kInvalidIndex
  // Indices of the nodes of the same level, one interval lower in μ, whose
  // regions touch this node's (the "lower-μ neighbours"). Every graph edge
  // is stored once, at its upper end.
  std::vector<uint32_t> lower_neighbors;
};

struct GraphDescription {
  std::vector<GraphNode> nodes;
  // Per canonical base vertex: index of the node whose region holds it (the
  // paper §4.2 reconstruction moves each node's submesh), or kInvalidIndex.
  // Empty when not stored.
  std::vector<uint32_t> vertex_node;
};

// How the decoder derives a segment's skin binding when it stores none (the
// SKNP chunk; absent: the defaults of SkinOptions in reconstruct.h, spread
// 0.5 and 400 steps). Consistent-connectivity segments, whose node motion is
// fitted to the blend, ask for wider weights than tracked ones.
struct SkinParameters {
  static constexpr uint32_t kMaxSpreadMilli = 100000;  // spread ≤ 100
  static constexpr uint32_t kMaxSteps = 100000;
  uint32_t spread_milli = 500;  // SkinOptions::spread × 1000, 1..kMaxSpreadMilli
  uint32_t max_steps = 400;     // SkinOptions::max_steps, 1..kMaxSteps
};

struct SkinInfluence {
  uint32_t node = 0;    // node index
  uint16_t weight = 0;  // in units of 1 / SkinBinding::weight_one
};

// Per canonical base vertex, up to kMaxInfluences (node, weight) pairs.
// Used entries come first and have weight > 0; unused entries are {0, 0}.
// The weights of a vertex with any influence sum to exactly weight_one; a
// vertex with none does not move. Empty `vertices` = no binding stored.
struct SkinBinding {
  static constexpr int kMaxInfluences = 4;
  uint16_t weight_one = 65535;  // the integer meaning weight 1.0 (1..65535)
  std::vector<std::array<SkinInfluence, kMaxInfluences>> vertices;
};

// Per canonical base vertex: the rest-frame basis B_v of its corrections
// (columns t1, t2, n) and the node whose rotation carries it (the largest
// skin weight; kInvalidIndex: none, world frame). See corrections.h.
// Derived from the base mesh and the binding, never stored.
struct CorrectionFrames {
  std::vector<Mat3> basis;
  std::vector<uint32_t> node;
};

// Trajectories of the segment's graph nodes, frame-major: element
// [t * node_count + n] is node n in frame t of the segment.
struct NodeTracks {
  uint32_t node_count = 0;
  uint32_t frame_count = 0;
  // Quantisation step of positions (absolute units, > 0): positions are
  // stored as round(p / step). DefaultTrackStep() gives the default.
  double step = 0;
  // Bits per smallest-three component of rotations (8..24). Component step
  // 1/(√2·(2^(bits-1)-1)): 12 bits ≈ 3.5e-4, i.e. ≤ 7e-4 rad of rotation
  // error; each bit more costs about one bit per component.
  int rotation_bits = 12;
  std::vector<Vec3> positions;                  // node_count × frame_count
  std::vector<Eigen::Quaterniond> rotations;    // node_count × frame_count, or empty
  std::vector<TrackStatus> status;              // node_count × frame_count

  size_t index(uint32_t frame, uint32_t node) const {
    return static_cast<size_t>(frame) * node_count + node;
  }
  const Vec3& position(uint32_t frame, uint32_t node) const { return positions[index(frame, node)]; }
};

// Quantisation steps of one frame's corrections (absolute units, > 0).
struct CorrectionSteps {
  double normal = 0, tangent = 0;
};

// How a segment's corrections are coded (docs/FORMAT.md §CORR, §CORA):
// kPerFrame, the CORR chunk of 1.2, models fresh in every frame; kAdaptive,
// the CORA chunk of 1.5, models carried from frame to frame and the sign of
// each value coded in the context of the neighbours' and its own last change.
// Same values either way; a reader before 1.5 skips CORA (pose layer alone).
enum class CorrectionCoding : uint8_t { kPerFrame, kAdaptive };

// Per-vertex corrections of a segment (CORR chunk since 1.2, CORA since 1.5;
// corrections.h says what they mean). values[t * vertex_count + v]
// holds vertex v's (t1, t2, n) components in segment frame t, in units of
// that frame's steps; the decoded offset is L_v(t) · (t1·tangent, t2·tangent,
// n·normal). Steps are per frame because the bound is relative to each
// frame's own bounding-box diagonal.
struct VertexCorrections {
  static constexpr int32_t kMaxValue = 1 << 30;  // |component|
  uint32_t vertex_count = 0;  // = the base mesh's vertex count
  uint32_t frame_count = 0;   // = the segment's frame count
  std::vector<CorrectionSteps> steps;          // frame_count
  // Per frame, how its values are predicted (docs/FORMAT.md §CORR): 0 from
  // the previous frame, 1 plus the mean change of the coded neighbours.
  std::vector<uint8_t> modes;                  // frame_count
  std::vector<std::array<int32_t, 3>> values;  // vertex_count × frame_count
  CorrectionCoding coding = CorrectionCoding::kAdaptive;  // how WriteContainer codes them
};

// A chunk this library does not interpret, kept verbatim (type + payload).
// Writers use it to carry future parts (e.g. per-frame residual corrections)
// without a format break; readers put every unknown chunk here.
struct ExtraChunk {
  std::string type;     // exactly 4 bytes, printable ASCII, not a known type
  std::string payload;
};

struct EncodedSegment {
  uint32_t first_frame = 0;   // index of the segment's first frame in the sequence
  uint32_t frame_count = 0;   // ≥ 1
  EncodedBaseMesh base_mesh;  // the base mesh: the segment's first frame, canonical
  GraphDescription graph;     // node_count = graph.nodes.size() = tracks.node_count
  SkinBinding binding;        // empty or one entry per canonical base vertex
  std::optional<SkinParameters> skin_parameters;  // SKNP; only without a stored binding
  NodeTracks tracks;          // frame_count = this->frame_count
  std::optional<VertexCorrections> corrections;  // CORR, CORA or CORS
  // Since 1.6 (CORS): the corrections are on the base mesh subdivided this
  // many times (subdivision.h; 1..kMaxSubdivisionLevels, CORA's coding), and
  // the corrected frames have the subdivided mesh's vertices and faces.
  // 0: on the base mesh itself (CORR, CORA).
  uint32_t subdivision_levels = 0;
  // Derived by BindSegments for a segment with corrections (not stored):
  // ComputeCorrectionFrames(CorrectedMesh(), its binding), so that decoding
  // a frame does not recompute the normals; with subdivision_levels > 0 the
  // subdivided mesh and binding too (SubdivideBase).
  CorrectionFrames correction_frames;
  Frame subdivided_mesh;
  SkinBinding subdivided_binding;
  // What the corrections apply to: the subdivided mesh and its binding when
  // subdivision_levels > 0 (after BindSegments), else the base mesh's.
  const Frame& CorrectedMesh() const { return subdivision_levels > 0 ? subdivided_mesh : base_mesh.mesh; }
  const SkinBinding& CorrectedBinding() const { return subdivision_levels > 0 ? subdivided_binding : binding; }
  std::vector<ExtraChunk> extra_chunks;  // written after the segment's chunks
};

struct EncodedSequence {
  uint32_t frame_count = 0;              // total; segments cover [0, frame_count) in order
  double fps = 0;                        // 0 = unknown
  std::vector<std::string> frame_names;  // empty, or one base name per frame (no directory)
  uint64_t source_bytes = 0;             // sum of the input files' sizes (0 = unknown)
  std::string encoder;                   // e.g. "amrg 0.1.0"
  std::optional<EncodedTexture> texture;
  // Several materials (MATL + TEXA, since 1.2): every material, and the
  // textures after the first (texture). Both empty for a sequence with one
  // material or none: its file has none of these chunks. A 1.1 reader skips
  // them and decodes every face with `texture`.
  std::vector<EncodedMaterial> materials;      // empty, or 2..kMaxMaterials
  std::vector<EncodedTexture> extra_textures;  // only with materials
  std::vector<EncodedSegment> segments;
  std::vector<ExtraChunk> extra_chunks;  // sequence-level, written before the first segment
};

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
// subdivided mesh's triangles). `frame_bytes` as above.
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

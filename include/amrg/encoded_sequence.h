// The in-memory contract between the encoder and the decoder (stages 6–8):
// the plain struct EncodedSequence and its parts. The encoder fills it, the
// container (container.h, stage 7) turns it into bytes and back bit-exactly,
// reconstruction and corrections (stage 6) read it. Its own header so that
// the stages before the container do not depend on it.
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
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "amrg/mesh.h"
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
  // The groups of vertices at one rest position (bit for bit; ≥ 2 each,
  // sorted, groups ordered by their first vertex). Welded corrections (CORW)
  // decode every vertex of a group at the group's mean.
  std::vector<std::vector<uint32_t>> coincident;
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

// A frame's local patch (the PTCH chunk since 1.8, PTCA since 1.9;
// remeshed segments):
// where the corrected pose layer does not reach the frame's surface within
// the bound (a hand the tracker lost, new geometry), the decoded triangles
// there are removed and the input's own triangles put in their place, as a
// small mesh of their own (frame_patch.h). The rest of the frame keeps the
// segment, so a local failure costs a few hundred bytes instead of a new
// base mesh.
struct FramePatch {
  uint32_t frame = 0;  // the segment's frame; a segment's patches ascend by frame
  // Triangles of the corrected mesh (CorrectedMesh()) the frame drops,
  // ascending, unique.
  std::vector<uint32_t> removed;
  // The triangles the frame gains: a BMSH payload (Draco; empty bytes: none)
  // with its FMAT payload, and their decode (canonical, as a base mesh's).
  EncodedBaseMesh mesh;
};

struct EncodedSegment {
  uint32_t first_frame = 0;   // index of the segment's first frame in the sequence
  uint32_t frame_count = 0;   // ≥ 1
  EncodedBaseMesh base_mesh;  // the base mesh: the segment's first frame, canonical
  GraphDescription graph;     // node_count = graph.nodes.size() = tracks.node_count
  SkinBinding binding;        // empty or one entry per canonical base vertex
  std::optional<SkinParameters> skin_parameters;  // SKNP; only without a stored binding
  NodeTracks tracks;          // frame_count = this->frame_count
  std::optional<VertexCorrections> corrections;  // CORR, CORA, CORS or CORW
  // Since 1.6 (CORS): the corrections are on the base mesh subdivided this
  // many times (subdivision.h; 1..kMaxSubdivisionLevels, CORA's coding), and
  // the corrected frames have the subdivided mesh's vertices and faces.
  // 0: on the base mesh itself (CORR, CORA).
  uint32_t subdivision_levels = 0;
  // Since 1.7 (CORW; remeshed segments): the corrected mesh's copies of one
  // rest position decode to one point, the mean of where each copy's own
  // correction puts it (CorrectionFrames::coincident): the seams Draco
  // splits and the cracks of the input stay closed whatever each copy's
  // local frame rounds to. At any subdivision level, 0 included; CORA's
  // coding.
  bool welded_corrections = false;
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
  // Since 1.8 (PTCH; 1.9 PTCA): local patches of some of the corrected
  // frames (only with corrections). A reader older than the chunk skips it
  // and decodes those frames without.
  std::vector<FramePatch> patches;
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

}  // namespace amrg

// The codec end to end: frames directory → EncodedSequence → .amrg bytes, and
// back to frames. Stages 1–7 in order; see README "Pipeline".
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "amrg/container.h"
#include "amrg/geodesic.h"
#include "amrg/reconstruct.h"
#include "amrg/reeb_graph.h"
#include "amrg/status.h"
#include "amrg/tracking.h"

namespace amrg {

struct EncoderOptions {
  ReebOptions reeb;                // levels R (default 4)
  MuOptions mu;                    // base points K, threads
  TrackerOptions tracker;          // matching, refinement, segment rule
  BaseMeshOptions base_mesh;       // Draco quantisation
  SkinOptions skin;                // weight spread
  // Track quantisation step as a share of the base frame's bounding-box
  // diagonal. 0 (the default): 1e-4 (0.01 %), or with corrections 8 % of
  // the bound where that is coarser (the corrections take up the rest; the
  // rotations' bits follow it too: src/segment_packing.cpp, PoseQuantisation).
  double track_step_share = 0;
  bool store_rotations = true;     // the tracker's node rotations (else derived at decode)
  // Error bound, in % of each frame's bounding-box diagonal: corrections
  // (corrections.h) are stored so that every decoded frame of a
  // consistent-connectivity segment is within it of its input frame, vertex
  // by vertex and so in both directions of the surface distance. The base
  // mesh's position bits follow it (capped by base_mesh.position_bits).
  double max_error_pct = 0.1;
  // No corrections: the pose layer alone (the paper's mode, smallest files).
  bool pose_only = false;
  // Tangential step / normal step of consistent segments' corrections (1:
  // one step, a cube of error; larger: a finer normal, which the surface
  // distance sees most, for coarser tangents). 0: by the bound, 3 at
  // max_error_pct ≥ 0.25 and 2 below (docs/RECONSTRUCTION.md). Remeshed
  // segments use 2.
  double tangent_step_ratio = 0;
  // λ ≥ 1: corrections are quantised on a grid λ times finer than the bound
  // needs, and a value keeps its predicted value (cheap to code) while that
  // is within the bound's half-step; 1 = plain rounding. 0: by the bound, 2
  // for consistent segments at max_error_pct ≥ 0.25 and 1 otherwise
  // (remeshed segments: 1).
  double correction_stickiness = 0;
  // Consistent segments: the bound's slack shared by a vertex's three
  // components (a vertex keeps its predicted correction while its whole
  // error is within the bound; AppendQuantizedFrame's kPerVertex) rather
  // than split into a box per component. The bound is the same and the
  // files smaller (samba E 0.5: 181 → 140 KB), but the errors sit nearer
  // the bound: the surface RMS at equal bytes is higher.
  bool correction_slack_per_vertex = false;
  // Tracked (remeshed) segments: their corrections move the base mesh
  // subdivided this many times (subdivision.h, at most 2; the CORW chunk of
  // 1.7, CORS in 1.6) onto each frame's surface, which halves per level the
  // chords between the corrected vertices. 0: the base mesh itself.
  uint32_t subdivision_levels = 1;
  // Tracked (remeshed) frames of a pose-only encode: samples per surface
  // with which the encoder measures each decoded frame's Hausdorff distance
  // to its input for the report (the frames are read a second time); 0 = not
  // measured. With corrections the bound is proven on every frame
  // (proven_distance.h), whatever this says.
  size_t tracked_error_samples = 2000;  // samba_tvm: +30 ms per frame (two surface trees, the queries)
  // Tracked frames whose measured error misses the bound start a new
  // segment, tracked afresh from them (a frame alone in a segment is its own
  // base mesh), so that the bound holds on remeshed input too. false: the
  // segments stay as tracked and the misses are reported (smaller files).
  bool restart_where_bound_missed = true;
  // Tracked frames that miss the bound try a local patch first (format 1.8,
  // frame_patch.h): the decoded triangles beyond the bound removed and the
  // input's own triangles there added. The frame keeps its segment where
  // the patched frame is within the bound and the patch takes at most
  // kPatchShareOfBaseMesh of the segment's base mesh bytes; else it
  // restarts as before. Only with restart_where_bound_missed.
  bool local_patches = true;
  // Tracked frames kept in memory, read and analysed, up to this many
  // vertices in all (about 150 B each), so that measuring a segment and
  // tracking frames afresh after a miss neither reads nor analyses them
  // again. 2^18 holds 51 of samba_tvm's frames: its encode took 6.1 s
  // against 8.8 s with none kept (one run each), peak RSS 66 against 27 MB.
  // The output does not depend on it; 0 keeps none.
  size_t analysed_vertex_budget = size_t{1} << 18;
  // Store each segment's skin binding (SKIN) instead of letting the decoder
  // derive it: the same binding, bit for bit, so the same decoded frames,
  // for more bytes (about 5 per base vertex) and a faster decode of short
  // files, whose time is mostly that derivation (docs/PERFORMANCE.md).
  // Segments of one node (keyframes) derive theirs at no cost: never stored.
  bool store_binding = false;
  double fps = 0;                  // 0 = unknown
  // 0: store the texture file as given; 1..100: transcode to JPEG at that quality.
  int texture_quality = 0;
  // Bits of the base meshes' texture coordinates (quantised over the UVs'
  // range). 0: by the texture, the fewest bits with 2^bits at least the
  // texels of the largest texture that the first frame's UV range spans, so
  // that a step is about one texel and a decoded UV within half a texel (10
  // bits for a 1024-texel texture over [0, 1], as Draco's default);
  // base_mesh.uv_bits where the sequence has UVs but no texture image.
  // 1..30: those bits.
  int uv_bits = 0;
  // Called after each frame is analysed (frame index, frame count).
  std::function<void(size_t, size_t)> progress;

  // Chunked encoding (docs/CHUNKS.md, join.h). Only frames first_frame ..
  // last_frame (inclusive, 0-based over ListFrames of the directory;
  // kLastFrame = the directory's last) are encoded: the file holds them as
  // its frames 0..count-1, under their own names, with the texture and
  // materials of the directory's first frame, and records first_frame
  // (SequenceFirstFrame) so that amrg-cat can check that chunks follow each
  // other. InvalidArgument when the range is empty or outside the directory.
  static constexpr uint32_t kLastFrame = 0xFFFFFFFFu;
  uint32_t first_frame = 0;
  uint32_t last_frame = kLastFrame;
  // > 0: a segment starts at every frame whose index in the directory is a
  // multiple of it (a keyframe interval), with nothing carried over from
  // the frames before: a one-process encode gives the segments, byte for
  // byte, of chunks that start at multiples of it, joined. 0: segments start
  // where the content asks only. The default bounds what an encoder and a
  // decoder hold (one segment) however long the sequence, and what a seek
  // decodes, for one base mesh per 600 frames (24 s at 25 fps).
  static constexpr uint32_t kDefaultSegmentEvery = 600;
  uint32_t segment_every = kDefaultSegmentEvery;
};

// What the encoder measured of one decoded frame.
struct FrameQuality {
  // Consistent-connectivity frames: the largest distance of a decoded vertex
  // to its input vertex, % of the frame's bbox diagonal (an upper bound of
  // the Hausdorff distance: the faces are the same). Tracked frames with
  // corrections (proven = true): the largest distance the proof of the bound
  // measured (proven_distance.h: every vertex of both meshes and every point
  // it split a triangle at, against the other surface; a lower bound of the
  // Hausdorff distance), and within_bound says whether every point of both
  // surfaces is proven within the bound. Tracked frames of a pose-only
  // encode (sampled = true): the Hausdorff distance by area-uniform sampling
  // plus every vertex, triangle centroid and edge midpoint (a lower
  // estimate). Remeshed keyframes quantised to the bound (keyframe = true):
  // the largest distance of a decoded vertex to the input vertex it stands
  // for, faces matched one to one (an upper bound, as for consistent
  // frames). < 0: not measured.
  double max_error_pct = -1;
  bool sampled = false;
  bool proven = false;
  bool within_bound = false;  // proven frames: every point within the bound
  bool keyframe = false;
  size_t correction_bytes = 0;  // the frame's share of the CORR chunk
  // Bytes of the frame's local patch, its share of the segment's PTCA or
  // PTCH chunk (frame_patch.h), 0 without one; max_error_pct is then the
  // patched frame's.
  size_t patch_bytes = 0;
  // Tracked frames: the measured error before any patch (max_error_pct
  // where the frame has none), and for proven ones whether they kept the
  // bound before it.
  double unpatched_error_pct = -1;
  bool unpatched_within_bound = false;
};

struct EncodeReport {
  size_t frames = 0, segments = 0, nodes = 0;
  uint64_t input_bytes = 0;
  uint64_t canonical_bytes = 0;    // 12 B/vertex + 12 B/triangle + 8 B/uv, all frames
  size_t predicted_node_frames = 0, node_frames = 0;
  // Segments (and their frames) whose frames all have the base frame's
  // vertices and faces (vertex_fit.h): motion fitted to the vertices, decoded
  // frames in the input's vertex order, faces and UVs.
  size_t consistent_segments = 0, consistent_frames = 0;
  size_t consistent_vertex_frames = 0;  // Σ vertices over consistent frames
  // Remeshed frames that started a new segment because their surface area
  // differs by more than 25 % from the segment's base frame (another shape).
  size_t shape_cuts = 0;
  // Remeshed frames that started a segment because, decoded with
  // corrections, they (or the probe of their segment's second frame) missed
  // the bound in the segment they were tracked in, or that came after such
  // misses on the last restart level (EncoderOptions::restart_where_bound_missed).
  size_t bound_restarts = 0;
  // Tracked frames that missed the bound and kept their segment with a
  // local patch (EncoderOptions::local_patches).
  size_t patched_frames = 0;
  // Frame analyses (clean, μ, Reeb graph) the encoder ran, restarts
  // included: remeshed frames encoded as keyframes after failed probes are
  // not analysed at all.
  size_t analysed_frames = 0;
  // Bytes per part (payloads, summed over segments).
  size_t bytes_total = 0, bytes_base_mesh = 0, bytes_texture = 0, bytes_binding = 0,
         bytes_tracks = 0, bytes_graph = 0, bytes_colors = 0, bytes_corrections = 0;
  size_t bytes_patches = 0;  // PTCA and PTCH payloads (not part of bytes_corrections)
  std::vector<FrameQuality> frame_quality;  // per frame of the sequence
  // Seconds per stage, summed over frames.
  double t_read = 0, t_clean = 0, t_mu = 0, t_graph = 0, t_track = 0, t_pack = 0;
  double t_measure = 0;  // of t_pack: measuring tracked frames' error
  // Per-frame repairs reported by the reader and the cleaner.
  int texture_width = 0, texture_height = 0;  // of the stored texture's source
  int uv_bits = 0;  // of the base meshes' texture coordinates (0: the frames have none)
  size_t duplicated_vertices = 0, degenerate_faces = 0, nonfinite_vertices = 0, tiny_components = 0;
  // What the reader (and the encoder) ignored or worked around, each
  // distinct line once (every frame of a sequence repeats its MTL's).
  std::vector<std::string> warnings;
};

// Runs the whole encoder on a frames directory. The returned sequence is
// canonical: WriteContainer of it, read back, decodes to the same frames.
StatusOr<EncodedSequence> EncodeFrames(const std::string& frames_dir, const EncoderOptions& options,
                                       EncodeReport* report = nullptr);

// EncodeFrames handing each segment to `sink` as soon as it is closed, in
// order, with the sequence's header as it stands (textures, materials, names
// of the frames read so far); the returned sequence has no segments. What
// EncodeToBytes uses, so that memory does not grow with the sequence.
using SegmentSink = std::function<Status(const EncodedSequence& header, EncodedSegment&& segment)>;
StatusOr<EncodedSequence> EncodeFramesToSink(const std::string& frames_dir, const EncoderOptions& options,
                                             const SegmentSink& sink, EncodeReport* report = nullptr);

// Convenience: EncodeFrames + WriteContainer (segment by segment, the same bytes).
StatusOr<std::string> EncodeToBytes(const std::string& frames_dir, const EncoderOptions& options,
                                    EncodeReport* report = nullptr);
// EncodeToBytes into the file `path` (written atomically, WriteFileAtomic's
// rules), each segment spilled to disk when it is closed: what amrg-encode
// uses; neither the segments nor the file are held in memory.
Status EncodeToFile(const std::string& frames_dir, const std::string& path, const EncoderOptions& options,
                    EncodeReport* report = nullptr);

// Derives the skin binding of every segment that stores none (the encoder
// stores none: see encoder.cpp), from the canonical base mesh and the node of
// each base vertex, and the correction frames of every segment with
// corrections. Deterministic; run once after ReadContainer.
// A segment's SKNP parameters, when it has them, override `options`.
Status BindSegments(EncodedSequence& sequence, const SkinOptions& options = {});
// BindSegments for one segment (a segment read alone: SequenceFile).
Status BindSegment(EncodedSegment& segment, const SkinOptions& options = {});
// The options BindSegments derives `segment`'s binding with.
SkinOptions SegmentSkinOptions(const EncodedSegment& segment, const SkinOptions& options = {});

// Frame `index` of the sequence (0-based over all segments): the segment's
// base mesh (connectivity, UVs, colours) with reconstructed positions: the
// pose layer, plus the segment's corrections unless `pose_only` (kPaper
// never applies them: they are relative to the kSkin blend).
StatusOr<Frame> DecodeFrame(const EncodedSequence& sequence, uint32_t index, ReconstructMethod method,
                            bool pose_only = false);

// Bytes of the sequence's parts as stored (payload sizes).
struct PartSizes {
  size_t base_mesh = 0, texture = 0, binding = 0, tracks = 0, graph = 0, corrections = 0, total = 0;
  size_t patches = 0;  // PTCH (since 1.8) or PTCA (since 1.9)
};
StatusOr<PartSizes> MeasureParts(const EncodedSequence& sequence);

}  // namespace amrg

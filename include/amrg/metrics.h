// Stage 8: metrics. Compression ratio and geometric error of a decoded
// sequence against its original; docs/METRICS.md defines every number.
//
// Geometric error of one frame pair (original A, decoded B):
//  - both surfaces are sampled area-uniformly (stratified, fixed seed), N
//    points each (SampleSurface);
//  - for every sample, the exact distance to the other surface (closest point
//    on its triangles through CGAL's AABB tree, SurfaceDistance);
//  - Hausdorff, RMS and mean distance per direction; symmetric = the larger
//    of the two (Metro's convention); in % of A's bounding-box diagonal;
//  - overlap error ε(τ): fraction of all 2N samples (both directions pooled)
//    farther than τ·diagonal from the other surface;
//  - D1 / D2 PSNR in the MPEG convention: the sample sets as point clouds,
//    each point's nearest point in the other cloud (kd-tree); D1 uses the
//    squared point-to-point distance, D2 its projection on the normal of the
//    nearest point; PSNR = 10 log10(diagonal² / MSE), capped at kPsnrCapDb;
//    symmetric = the lower of the two directions.
// Vertex-to-vertex error, only where both frames have the same vertex count:
// vertex v of one is taken to be vertex v of the other (file order), and
// |p_v − p̃_v| is measured directly; no surfaces, no sampling.
// Everything is deterministic: the same numbers for any thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"
#include "amrg/surface_distance.h"

namespace amrg {

// ------------------------------------------------------------------ sampling

struct SurfaceSample {
  Vec3 position;
  Vec3 normal;        // unit normal of the triangle it lies on
  uint32_t triangle;  // index into the mesh's triangles
};

// `count` points spread over the surface in proportion to area: sample k
// lies at cumulative area (k + u_k)/count · total (stratified), at a uniform
// random point of that triangle. u_k and the barycentric draws come from a
// counter-based generator keyed by (seed, k): the result depends only on the
// mesh, count and seed. Zero-area triangles get no samples; a mesh without
// area gives an empty vector.
std::vector<SurfaceSample> SampleSurface(const std::vector<Vec3>& positions,
                                         const std::vector<Triangle>& triangles, size_t count,
                                         uint64_t seed);

// Sum of triangle areas.
double SurfaceArea(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles);

// ------------------------------------------------------------------ distance

// ------------------------------------------------------------------ one frame

// PSNR reported when the MSE is zero or the PSNR would exceed it.
constexpr double kPsnrCapDb = 200.0;
// 10 log10(peak² / mse), capped at kPsnrCapDb.
double Psnr(double mse, double peak);

struct EvalOptions {
  double tau = 0.01;            // overlap threshold, fraction of the diagonal
  size_t samples = 100000;      // points per surface per frame
  uint64_t seed = 0x616D7267;   // sampling seed ("amrg")
  int threads = 0;              // 0 = all cores (TBB default)
  // Also every vertex, every triangle's centroid and its edges' midpoints,
  // of each mesh against the other surface, in the Hausdorff distance only
  // (RMS and the rest stay the samples'): a spike narrower than the
  // samples' spacing ends at a vertex, and a triangle bridging a fold of the
  // other surface is farthest inside, a sliver along its long edges. The
  // encoder's own measure uses it; amrg-eval does not.
  bool vertices_in_hausdorff = false;
};

// Error of one direction (from the samples of one surface to the other).
struct OneSidedError {
  size_t samples = 0;
  double hausdorff = 0;   // absolute units
  double rms = 0;
  double mean = 0;
  size_t beyond_tau = 0;  // samples farther than tau · diagonal
  double d1_mse = 0;      // point-to-point, nearest sample of the other set
  double d2_mse = 0;      // point-to-plane
};

// Vertex-to-vertex error of one frame pair with equal vertex counts.
struct VertexError {
  double rms_pct = 0;  // 100/diagonal · √(mean_v |p_v − p̃_v|²)
  double max_pct = 0;  // 100/diagonal · max_v |p_v − p̃_v|
  // Absolute sums over the frame's vertices, kept for the sequence's
  // Karni–Gotsman error (which pools all vertices of all frames).
  double squared_error_sum = 0;      // Σ_v |p_v − p̃_v|²
  double squared_deviation_sum = 0;  // Σ_v |p_v − m|², m = mean original vertex
};

struct FrameError {
  size_t frame = 0;
  size_t vertices = 0, triangles = 0;                  // original
  size_t decoded_vertices = 0, decoded_triangles = 0;
  double diagonal = 0;                                 // original's bbox diagonal
  OneSidedError original_to_decoded, decoded_to_original;
  // Symmetric values (see the top of this file).
  double hausdorff_pct = 0, rms_pct = 0, mean_pct = 0;
  double overlap = 0;                                  // fraction in [0, 1]
  double d1_psnr_db = 0, d2_psnr_db = 0;
  // Filled by EvaluateSequence; empty where not applicable.
  std::optional<double> seam_gap_pct;
  std::optional<double> jitter_pct;
  // Set by CompareFrames when both frames have the same vertex count;
  // EvaluateSequence clears it in every frame unless all frames have it.
  std::optional<VertexError> vertex;
};

// Compares one frame pair. The frame index is left 0. `original_surface`,
// when given, is SurfaceDistance::Build of the original's positions and
// triangles (a caller that has it already; the result is the same).
StatusOr<FrameError> CompareFrames(const Frame& original, const Frame& decoded,
                                   const EvalOptions& options, const SurfaceDistance* original_surface = nullptr);

// ------------------------------------------------------------------ matched vertices

// The largest distance between a vertex of `input` (one that a face uses)
// and the vertex of `decoded` it is matched to, where the matching carries
// the input's faces onto the decoded faces one to one (as multisets of
// corner positions: copies of one position are one; a face of zero area on
// one side only must lie on faces with area there); none where a vertex has
// no match or the faces differ. Where it is given, every point of every decoded face is within it of the
// same barycentric point of its input face and the other way round: it
// bounds the Hausdorff distance, with no sampling. The match is the nearest
// decoded vertex in the largest coordinate difference (within `radius`):
// quantisation puts each vertex on its own grid point, within half a step
// on every axis, and every other grid point at least half a step away on
// one, so on a grid this match is the vertex's own point (Euclidean
// nearness is not, near a cell's corner).
std::optional<double> MatchedVertexBound(const Frame& input, const Frame& decoded, double radius);

// ------------------------------------------------------------------ seams, jitter

// Largest distance between two vertices of one group, over all groups
// (0 without groups). Vertex indices must be in range of `positions`.
double SeamGap(const std::vector<std::vector<uint32_t>>& groups,
               const std::vector<Vec3>& positions);

// Σ_i |a_dec,i − a_orig,i|² with a = x(t+1) − 2x(t) + x(t−1); all six
// arrays the same size.
double AccelerationErrorSquaredSum(const std::vector<Vec3>& orig_prev,
                                   const std::vector<Vec3>& orig_cur,
                                   const std::vector<Vec3>& orig_next,
                                   const std::vector<Vec3>& dec_prev,
                                   const std::vector<Vec3>& dec_cur,
                                   const std::vector<Vec3>& dec_next);

// ------------------------------------------------------------------ sequences

// Where frames come from: a directory of meshes, an in-memory vector, a
// decoder. Load(i) may be called for any index, from one thread at a time;
// EvaluateSequence calls it in order 0, 1, 2, ...
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual size_t frame_count() const = 0;
  virtual StatusOr<Frame> Load(size_t index) = 0;
  virtual std::string frame_name(size_t index) const { return "frame " + std::to_string(index); }
  // Size on disk of frame `index`'s own file (0 when not a file).
  virtual uint64_t frame_file_bytes(size_t /*index*/) const { return 0; }
  // Bytes of the whole representation (a .amrg file, a directory's files)
  // and of its geometry alone (without texture images); empty if unknown.
  virtual std::optional<uint64_t> total_bytes() const { return std::nullopt; }
  virtual std::optional<uint64_t> geometry_bytes() const { return std::nullopt; }
};

// The frames of a directory (ListFrames order, read with ReadFrame).
// total_bytes = all regular files directly in the directory; geometry_bytes
// = the frame files alone.
StatusOr<std::unique_ptr<FrameSource>> OpenFrameDirectory(const std::string& directory);

// Frames held in memory (tests, benches); sizes unknown unless given.
std::unique_ptr<FrameSource> MakeVectorFrameSource(std::vector<Frame> frames,
                                                   std::optional<uint64_t> total_bytes = {},
                                                   std::optional<uint64_t> geometry_bytes = {});

// Hook for `amrg-eval ORIGINAL IN.amrg`: opens a .amrg file as decoded
// frames, with total_bytes = the file size and geometry_bytes = the file
// without its texture chunks. Until the decoder exists this returns
// kUnsupported (".amrg input needs the decoder"); the decoder's author
// replaces the definition in src/metrics.cpp.
StatusOr<std::unique_ptr<FrameSource>> OpenAmrgFrameSource(const std::string& path);

struct SizeReport {
  uint64_t input_bytes = 0;          // Σ original frame files on disk
  uint64_t input_texture_bytes = 0;  // original texture images (once each)
  uint64_t canonical_bytes = 0;      // Σ_frames 12 V + 12 F + 8 UV
  uint64_t vertex_frames = 0;        // Σ_frames original vertex count
  std::optional<uint64_t> bytes;           // compressed, everything
  std::optional<uint64_t> bytes_geometry;  // compressed, without texture
  // input_bytes / bytes, canonical_bytes / bytes, 8 bytes / vertex_frames;
  // the *_geometry variants use bytes_geometry. Empty when the size is
  // unknown or zero.
  std::optional<double> ratio_input, ratio_canonical, bpvf;
  std::optional<double> ratio_input_geometry, ratio_canonical_geometry, bpvf_geometry;
};

// Fills the ratio / bpvf fields from the byte counts (after changing them).
void ComputeRatios(SizeReport* sizes);

// Vertex-to-vertex error of a sequence (from the frames' VertexError).
struct SequenceVertexError {
  double rms_pct = 0;  // sqrt(mean over frames of frame rms_pct²)
  double max_pct = 0;  // the worst frame's
  size_t rms_worst_frame = 0, max_worst_frame = 0;
  // Karni–Gotsman: 100 · sqrt(Σ_f squared_error_sum / Σ_f squared_deviation_sum),
  // in percent of the original's spread about its per-frame mean (not of the
  // diagonal).
  double kg_error = 0;
};

// Sequence aggregates (DESIGN stage 8): Hausdorff = the worst frame's, RMS =
// sqrt(mean of frame RMS²), the others the mean over frames; seam gap = the
// worst frame's; jitter = sqrt(mean over frames of frame jitter²). Each with
// the worst frame (largest error, lowest PSNR).
struct SequenceError {
  size_t frames = 0;
  double hausdorff_pct = 0, rms_pct = 0, mean_pct = 0, overlap = 0;
  double d1_psnr_db = 0, d2_psnr_db = 0;
  size_t hausdorff_worst_frame = 0, rms_worst_frame = 0, mean_worst_frame = 0,
         overlap_worst_frame = 0, d1_worst_frame = 0, d2_worst_frame = 0;
  std::optional<double> seam_gap_pct, jitter_pct;
  std::optional<size_t> seam_gap_worst_frame, jitter_worst_frame;
  // Only when every frame has FrameError::vertex.
  std::optional<SequenceVertexError> vertex;
};

struct SequenceReport {
  EvalOptions options;
  std::vector<FrameError> frames;
  SequenceError sequence;
  SizeReport sizes;
};

// Aggregates per-frame errors (frames must be non-empty).
SequenceError SummarizeFrames(const std::vector<FrameError>& frames);

using EvalProgress = std::function<void(size_t done, size_t total)>;

// Compares two sequences frame by frame (same frame count required). Frames
// are loaded in order and compared in parallel, a few at a time.
//  - Seam gap, per frame t: the decoded frames form runs of identical
//    triangle lists; in the first frame of each run, vertices at identical
//    positions form groups (CoincidentVertexGroups); frame t's gap is the
//    largest distance within a group at frame t (SeamGap), in % of the
//    original's diagonal. Always defined (0 without groups).
//  - Jitter, per frame 1 <= t <= T−2: only when every original and decoded
//    frame has one and the same vertex count (consistent connectivity);
//    sqrt(AccelerationErrorSquaredSum / V) in % of the diagonal of t.
//  - Vertex error: only when original and decoded frame have the same vertex
//    count in every frame t (the count may change from frame to frame);
//    otherwise FrameError::vertex and SequenceError::vertex are empty.
StatusOr<SequenceReport> EvaluateSequence(FrameSource& original, FrameSource& decoded,
                                          const EvalOptions& options,
                                          const EvalProgress& progress = {});

}  // namespace amrg

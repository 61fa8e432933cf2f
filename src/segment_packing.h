// The encoder's segments as stored (stage 7's input), shared by the two
// kinds of segment it builds (consistent_segment.h, tracked_pass.h) and by
// EncodeFramesToSink (encoder.cpp): the base frame kept while frames stream
// by, the graph and tracks as stored, the base mesh's position bits and the
// corrections' steps that follow the bound, keyframes, and the closed loop's
// proof (the decoder's path gives what the corrections were quantised
// against). Internal to the library.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "amrg/codec.h"
#include "amrg/corrections.h"

namespace amrg::internal {

inline double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// What the encoder keeps of a segment's base frame while the rest streams by.
struct BaseFrame {
  Frame frame;
  std::vector<uint32_t> frame_to_welded;
  std::vector<uint32_t> welded_node;  // VertexNodesWithHosts: small pieces follow their host
};

// Node of each canonical (Draco-decoded) vertex: the node of the nearest
// original vertex. Draco only quantises and reorders, so the nearest original
// vertex is the vertex itself (or a seam twin at the same position).
std::vector<uint32_t> CanonicalVertexNodes(const Frame& canonical, const BaseFrame& base,
                                           const std::unordered_map<uint32_t, uint32_t>& node_to_track);

// Node of each vertex of an exact-layout canonical mesh: vertex v is the base
// frame's vertex v.
std::vector<uint32_t> ExactVertexNodes(const BaseFrame& base, const std::unordered_map<uint32_t, uint32_t>& node_to_track);

std::unordered_map<uint32_t, uint32_t> NodeToTrack(const TrackSegment& track);

// The graph nodes as stored: the tracks' nodes with their lower-μ neighbours.
std::vector<GraphNode> StoredGraphNodes(const TrackSegment& track);

// How finely the pose layer is stored. Pose-only, or where the bound is
// fine: positions on a step of 1e-4 of the diagonal and 12 bits per
// rotation component (each bit more costs about one per component, and
// the pose fit is off by far more). With corrections, the step is
// kTrackStepShareOfBound of the bound where that is coarser, and the
// rotations take the fewest bits (10 at least) whose error at a tenth of
// the diagonal from the node stays within half the step: a coarser pose
// layer the corrections make up for costs fewer bytes than it adds to them
// (samba E 1: 131 940 -> 126 124 B, surface RMS 0.1084 -> 0.1081 %;
// samba_tvm E 1: 103 678 -> 97 119 B, 0.1342 -> 0.1348 %; docs/BENCHMARKS.md).
// An explicit EncoderOptions::track_step_share sets the step; the
// rotations still follow the bound.
constexpr double kDefaultTrackStepShare = 1e-4;
constexpr double kTrackStepShareOfBound = 0.08;
struct PoseQuantisation {
  double step_share = kDefaultTrackStepShare;
  int rotation_bits = 12;
};
PoseQuantisation PoseQuantisationFor(const EncoderOptions& options);

// The tracks of `frames` (segment frame indices) as stored, quantised.
StatusOr<NodeTracks> StoredTracks(const TrackSegment& track, const std::vector<uint32_t>& frames, double diagonal,
                                  bool store_rotations, const EncoderOptions& options);

// The segment as stored, from its tracks and its canonical base mesh.
StatusOr<EncodedSegment> PackSegment(const TrackSegment& track, EncodedBaseMesh base_mesh,
                                     std::vector<uint32_t> vertex_node, double diagonal, bool store_rotations,
                                     const EncoderOptions& options);

// A base mesh in pieces that gap bridges join: its binding diffuses across
// the bridges (no crack at a seam between two pieces) and is stored, since
// the decoder derives bindings within pieces only (reconstruct.h). An
// empty binding when the base mesh has no bridges. Used for consistent
// segments, whose fit targets the blend: on the 40-frame --pieces figure
// vertex max 1.37 -> 0.80 %, Hausdorff 0.86 -> 0.62 % for +64 KB. Tracked
// segments keep the derived binding: there it changed nothing measurable
// (surface RMS 0.125 %, Hausdorff 1.55 -> 1.50 %) for +62 KB (docs/PIECES.md).
StatusOr<SkinBinding> BindAcrossPieces(const Frame& canonical, const std::vector<uint32_t>& vertex_node,
                                       uint32_t node_count, SkinOptions skin);

// Remeshed (tracked) segments: their corrections are normal offsets, with
// tangents only where the normal line misses the surface, and every decoded
// frame is proven within the bound (proven_distance.h) rather than held to
// it vertex by vertex, so the quantiser is chosen for bytes against surface
// RMS (docs/RECONSTRUCTION.md, "The surface corrections' quantiser"): a
// normal step of about a third of the bound (tangents 4 times it, so that
// an off-normal vertex's box corner is the bound), and a dead zone, a value
// keeping its prediction while its target is within 0.8 steps of it (most
// frame-to-frame changes were ±1 flickers of a target near a half step).
// Against tangents twice the normal step and plain rounding, on five
// remeshed sequences at E 1, 0.5 and 0.3: 5–18 % fewer bytes at equal
// surface RMS on each. The base mesh's position bits follow the normal step.
constexpr double kSurfaceTangentStepRatio = 4.0;
constexpr double kSurfaceKeepSteps = 0.8;

enum class CorrectionKind { kVertex, kSurface };

// Consistent segments at a coarse bound (E ≥ 0.25 %) and at a fine one are
// quantised differently by default (docs/RECONSTRUCTION.md):
// - λ = --stickiness: 2 at a coarse bound, 1 at a fine one. Coarse: values
//   change rarely, and landing on a finer grid when they do buys RMS for
//   about a bit per change; fine: the changes are many and the bit is not
//   worth it.
// - tangent / normal step: 3 at a coarse bound, where the surface distance
//   is what shows; 2 at a fine one (near-lossless), where the vertex-to-
//   vertex error counts as much (samba at 7.66 bpvf: KG 0.062 % against
//   0.070 % with 3).
// Remeshed segments keep λ = 1, the ratio kSurfaceTangentStepRatio and the
// slack kSurfaceKeepSteps.
constexpr double kCoarseBoundPct = 0.25;

bool CoarseBound(const EncoderOptions& options);

double Stickiness(const EncoderOptions& options, CorrectionKind kind);

double TangentStepRatio(const EncoderOptions& options, CorrectionKind kind);

// The steps a bound (absolute) needs with plain rounding.
CorrectionSteps BoundSteps(double bound, const EncoderOptions& options, CorrectionKind kind);

// The corrections' quantisation grid for a bound: λ times finer than the
// bound alone needs.
CorrectionSteps QuantisationSteps(double bound, const EncoderOptions& options, CorrectionKind kind);

// The quantiser's slack on that grid (AppendQuantizedFrame: a value keeps
// its prediction while its target is within this many steps): λ/2 for
// consistent segments, whose every vertex is held within the bound by its
// box; λ · kSurfaceKeepSteps for remeshed ones, whose frames are proven.
double PredictionSlack(const EncoderOptions& options, CorrectionKind kind);

// Base mesh position bits when corrections follow: a step no finer than the
// normal step the bound needs (frame 0's corrections absorb the rest, and
// every later frame predicts it from frame 0), capped by the options' bits.
int BasePositionBitsFor(const Frame& frame, double normal_step, int max_bits);

// A tracked segment (remeshed frames): canonical base mesh in Draco's order.
// A remeshed segment's base mesh: the frame, canonical.
StatusOr<EncodedBaseMesh> EncodeTrackedBaseMesh(const Frame& frame, const EncoderOptions& options);

StatusOr<EncodedSegment> PackTrackedSegment(const TrackSegment& track, const BaseFrame& base,
                                            const EncoderOptions& options);

// A remeshed segment of one frame (a keyframe): nothing in it moves, so one
// node holds every vertex, at rest. Its graph and tracks take a few bytes
// instead of the tracked graph's (about 1.3 KB on samba_tvm), and the frame
// needs no μ or Reeb graph. Frame 0 decodes as for any tracked segment:
// the base mesh, skinned by identity, plus frame 0's corrections if any.
StatusOr<EncodedSegment> PackStillSegment(int frame_index, const Frame& frame, EncodedBaseMesh base_mesh,
                                          const EncoderOptions& options);

// A remeshed keyframe quantised to the bound (--max-error): its base mesh
// with the fewest position bits whose decoded vertices are all within the
// bound of the frame's (MatchedVertexBound, metrics.h), so that it needs neither
// corrections nor a sampled measure, and the bound holds by construction.
// The bits start at what the quantisation grid's worst case (half a step
// per axis) allows and rise, a few times at most, where the decode is not
// proven (rounding, a thin face collapsed to zero area). None where no bit
// count is (a frame whose faces Draco drops): the keyframe then takes
// corrections and the measure.
struct BoundedKeyframe {
  EncodedSegment segment;
  double vertex_distance = 0;  // absolute
};
StatusOr<std::optional<BoundedKeyframe>> PackBoundedKeyframe(int frame_index, const Frame& frame,
                                                              const EncoderOptions& options);

constexpr uint32_t kConsistentSkinSpreadMilli = 1000;

// A scene cut between remeshed frames: the surface area changes by more than
// this share of the segment's base frame's. A moving body keeps its area
// within a few per cent (over samba_tvm, cesiumman_walk_tvm and samba every
// third frame: 0.964 .. 1.006 of the first); a different object does not
// (a cube, then a dancer: the tracker would deform the cube into her).
constexpr double kShapeCutAreaShare = 0.25;

// Order-sensitive hash of positions' bits: the encoder's record of what it
// decoded, checked against a second decode when the segment is packed.
uint64_t HashPositions(const std::vector<Vec3>& positions);

// The closed loop's proof: the decoder's path (whole tracks, its binding,
// ReconstructCorrected) gives bit for bit the positions each frame's
// corrections were quantised against (`hashes`, HashPositions).
Status CheckClosedLoop(const EncodedSegment& bound, const CorrectionFrames& frames,
                       const std::vector<uint64_t>& hashes);

}  // namespace amrg::internal

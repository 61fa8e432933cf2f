// Stage 5b: node tracks. Every finest-level node of a segment's base frame
// gets a pose (position, rotation, status) in every frame of the segment.
// The rules are in docs/TRACKING.md; in short, per pushed frame t:
//
//  1. Topology matching (matching.h) of frame t-1's graph to frame t's, the
//     nodes of t-1 predicted at their position moved by their velocity.
//  2. Each base node k knows the nodes of frame t-1 its region lies on; their
//     matches in frame t are its candidates. No candidate: k lost its match.
//  3. Refinement: k's base region (a sample of its vertices, with normals and
//     μ) is registered rigidly onto the surface of frame t, restricted to the
//     candidates and their neighbours, from the pose predicted by constant
//     velocity; correspondences are searched in (position, μ) space, residuals
//     are point-to-plane, neighbouring nodes are tied at their common border.
//     The registration is against the BASE region (not the previous frame),
//     so shape errors do not accumulate. A fit with too few inliers or a large
//     residual is rejected (the node lost its match).
//  4. A node that lost its match is predicted from its nearest matched graph
//     neighbours (their rigid motions applied to it) and flagged kPredicted;
//     it is picked up again as soon as a candidate fits.
//  5. Segments: when more than `segment_predicted_share` of the nodes are
//     predicted in more than `segment_bad_frames` consecutive frames, the
//     segment ends and frame t starts a new one as its base frame.
//
// Streaming: Push() takes one frame at a time; the tracker keeps the previous
// graph (no mesh), the base regions' samples and the tracks.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/matching.h"
#include "amrg/reeb_graph.h"
#include "amrg/status.h"
#include "amrg/track_status.h"
#include "amrg/types.h"

namespace amrg {

struct TrackerOptions {
  MatchOptions match;

  // Refinement (step 3). Off: a node's motion is the motion of the barycentre
  // of the nodes it matched (the plain node-to-node copy).
  bool refine = true;
  int samples_per_node = 32;       // base vertices per node, farthest-point sampled
  int icp_iterations = 6;
  // A node whose step (translation + rotation x 5% of the diagonal) falls
  // below this share of the diagonal keeps its correspondences from then on.
  double settle_tolerance = 1e-3;
  // In the correspondence search a difference of 1 in μ_N counts as this
  // share of the bounding-box diagonal (μ is nearly pose invariant: it keeps
  // a region from sliding along a limb).
  double mu_weight = 0.1;
  double point_weight = 0.0;       // point-to-point term, relative to point-to-plane (helps only where vertices correspond)
  double joint_weight = 1.0;       // ties of neighbouring nodes at their border
  double prior_weight = 0.01;      // pull towards the predicted pose (keeps degenerate fits still)
  double max_distance = 0.05;      // correspondence gate, share of the diagonal
  // A vertex outside the node's candidates (and their neighbours) counts this
  // share of the diagonal farther in the search: topology steers the search
  // without forbidding the surface where a topology change put the region.
  double outside_penalty = 0.02;
  // Re-acquisition: frame t's nodes in the base node's own interval (±1)
  // within this share of the diagonal (or twice the region's extent) of its
  // predicted position are candidates too.
  double reacquire_radius = 0.03;
  double min_normal_dot = 0.3;     // correspondences whose normals disagree more are dropped
  double min_inlier_share = 0.4;   // below: fit rejected
  double max_rms = 0.03;           // share of the diagonal; above: fit rejected
  double velocity_damping = 0.8;   // share of the last frame's motion carried into the prediction
  // Where the velocity prediction and the motion of the matched nodes
  // disagree, start from whichever the surface supports better.
  bool graph_start = true;
  // Also match the base graph (at the tracks' predicted positions) to every
  // frame: its matches join the candidates and offer a third start.
  bool base_matching = true;

  // Segment rule (step 5).
  double segment_predicted_share = 0.3;
  int segment_bad_frames = 5;
};

// TrackStatus (kMatched / kPredicted): track_status.h, stored as it is by the container.
const char* TrackStatusName(TrackStatus status);  // "matched" / "predicted"

struct NodePose {
  Vec3 position = Vec3::Zero();
  // Unit quaternion taking the base frame's orientation of the node's region
  // to this frame's: x(t) ≈ rotation · (x(base) − base_position) + position.
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  // 0: the rotation was not observed (copied from neighbours or kept);
  // 1: well determined by the registration.
  float rotation_confidence = 0.0f;
  TrackStatus status = TrackStatus::kMatched;
};

struct NodeTrack {
  uint32_t id = 0;       // finest-level node index in the base frame's graph
  int interval = 0;      // its μ interval at level R
  // Indices into the base frame file's own vertex list: every frame vertex
  // whose welded vertex belongs to the node (sorted). May be empty for a thin
  // node that holds no vertex.
  std::vector<uint32_t> region_vertices;
  std::vector<uint32_t> neighbors;  // ids of adjacent nodes (base graph edges)
  // Barycentre of region_vertices (each listed vertex once) in the base frame;
  // the node's barycentre when it has no vertex. = poses[0].position.
  Vec3 base_position = Vec3::Zero();
  std::vector<NodePose> poses;      // one per frame of the segment, first..last
};

struct TrackSegment {
  int first_frame = 0;
  int last_frame = -1;
  int base_frame = 0;    // = first_frame
  int levels = 0;        // R of the graphs
  std::vector<NodeTrack> nodes;

  int frame_count() const { return last_frame - first_frame + 1; }
  size_t predicted_node_frames() const;
};

struct TrackerStats {
  size_t frames = 0;
  size_t node_frames = 0;
  size_t predicted_node_frames = 0;
  size_t segments = 0;
  size_t lost_matches = 0;    // node-frames whose topology match was lost (no candidate)
  size_t rejected_fits = 0;   // node-frames whose registration was rejected
  size_t graph_starts = 0;    // registrations started from the topology match's motion, not the velocity
  double match_ms = 0;    // total time in topology matching
  double refine_ms = 0;   // total time in registration and prediction
};

class Tracker {
 public:
  explicit Tracker(const TrackerOptions& options = {});
  ~Tracker();
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  // Frame `frame_index` (frames must come in order, one apart: 0, 1, 2, ...
  // or any start). `graph` must be built on `mesh` and `mu`, with the same
  // number of levels for every frame. InvalidArgument otherwise.
  Status Push(int frame_index, const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph);

  // The segment being tracked (its last pose is the last pushed frame's).
  const TrackSegment& current() const;
  const TrackerStats& stats() const;

  // Segments that are complete (a later frame started a new one), in order;
  // they are handed over and no longer kept (long streams: flush them).
  std::vector<TrackSegment> TakeClosedSegments();

  // Ends tracking: every segment not yet taken, in order (the tracker is then
  // empty and may start again).
  std::vector<TrackSegment> Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// --- Ground truth (the project's measurement of tracking; issue 3).
//
// A consistent sequence keeps vertex i at the same body point in every frame,
// so the true motion of node k is the motion of the barycentre c_k of its
// region vertices. Error of node k at frame t (t ≠ base):
//   |(p_k(t) − p_k(base)) − (c_k(t) − c_k(base))| / diagonal(t)
// with diagonal(t) the bounding-box diagonal of the truth frame t. When the
// tracked sequence was remeshed (its base frame is not the truth's), each
// region vertex stands for the nearest vertex of the truth's base frame.
struct TrackingError {
  double mean = 0;          // % of the diagonal
  double p95 = 0;           // %
  double max = 0;           // %
  size_t node_frames = 0;   // measured (nodes without region vertices are skipped)
  size_t predicted = 0;     // of all node-frames of the segment, base frame excluded
  size_t total = 0;
  std::vector<double> errors;  // every measured node-frame, %
  double predicted_share() const { return total ? static_cast<double>(predicted) / total : 0.0; }
};

// `tracked_base` = positions of the tracked sequence's base frame file (to map
// region vertices onto the truth); pass an empty vector when the tracked
// sequence is the truth itself. `truth[i]` = positions of the truth frame
// segment.first_frame + i, for every frame of the segment.
TrackingError MeasureTrackingError(const TrackSegment& segment, const std::vector<Vec3>& tracked_base,
                                   const std::vector<std::vector<Vec3>>& truth);

}  // namespace amrg

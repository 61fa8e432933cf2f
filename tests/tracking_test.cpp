// Node tracking (include/amrg/tracking.h): the streaming API, region
// vertices, rigid motion, the segment rule, a hand touching the body
// (a topology change in the remeshed figure) and the project's measurement of
// tracking against ground truth on the shared sequences (issue 3's targets).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"
#include "amrg/synth.h"
#include "amrg/tracking.h"
#include "test_util.h"

namespace amrg {
namespace {

struct Prepared {
  std::vector<Vec3> frame_positions;
  CleanMesh mesh;
  MuField mu;
  ReebGraph graph;
};

Prepared Prepare(const Frame& frame, int levels = 4) {
  Prepared p;
  p.frame_positions = frame.positions;
  auto mesh = CleanFrame(frame);
  EXPECT_TRUE(mesh.ok()) << mesh.status().ToString();
  p.mesh = std::move(mesh).value();
  auto mu = ComputeMu(p.mesh);
  EXPECT_TRUE(mu.ok()) << mu.status().ToString();
  p.mu = std::move(mu).value();
  ReebOptions ro;
  ro.levels = levels;
  auto graph = BuildReebGraph(p.mesh, p.mu, ro);
  EXPECT_TRUE(graph.ok()) << graph.status().ToString();
  p.graph = std::move(graph).value();
  return p;
}

double Diagonal(const std::vector<Vec3>& positions) { return BoundingBoxDiagonal(positions); }

TEST(Tracker, RejectsFramesOutOfOrder) {
  const Prepared p = Prepare(MakeStarFigure(3));
  Tracker tracker;
  ASSERT_TRUE(tracker.Push(5, p.mesh, p.mu, p.graph).ok());
  EXPECT_TRUE(tracker.Push(6, p.mesh, p.mu, p.graph).ok());
  const Status skipped = tracker.Push(8, p.mesh, p.mu, p.graph);
  EXPECT_EQ(skipped.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(skipped.message().find("frame 8"), std::string::npos) << skipped.message();
  MuField wrong = p.mu;
  wrong.mu.pop_back();
  EXPECT_EQ(tracker.Push(7, p.mesh, wrong, p.graph).code(), StatusCode::kInvalidArgument);
  const auto segments = tracker.Finish();
  ASSERT_EQ(segments.size(), 1u);
  EXPECT_EQ(segments[0].first_frame, 5);
  EXPECT_EQ(segments[0].base_frame, 5);
  EXPECT_EQ(segments[0].last_frame, 6);
  for (const NodeTrack& node : segments[0].nodes) EXPECT_EQ(node.poses.size(), 2u);
}

TEST(Tracker, RegionVerticesPartitionTheFrame) {
  // Duplicate every vertex of a few faces (a UV seam): both copies must be
  // listed in the node of their welded vertex.
  Frame frame = MakeStarFigure(3);
  const size_t original = frame.positions.size();
  for (size_t f = 0; f < 20; ++f) {
    Triangle& tri = frame.triangles[f];
    for (int c = 0; c < 3; ++c) {
      frame.positions.push_back(frame.positions[tri[c]]);
      tri[c] = static_cast<uint32_t>(frame.positions.size() - 1);
    }
  }
  const Prepared p = Prepare(frame);
  Tracker tracker;
  ASSERT_TRUE(tracker.Push(0, p.mesh, p.mu, p.graph).ok());
  const TrackSegment& seg = tracker.current();
  ASSERT_EQ(seg.nodes.size(), p.graph.finest().nodes.size());
  std::vector<int> seen(frame.positions.size(), 0);
  for (const NodeTrack& node : seg.nodes) {
    EXPECT_TRUE(std::is_sorted(node.region_vertices.begin(), node.region_vertices.end()));
    Vec3 sum = Vec3::Zero();
    for (uint32_t v : node.region_vertices) {
      ASSERT_LT(v, frame.positions.size());
      ++seen[v];
      sum += frame.positions[v];
      EXPECT_EQ(p.graph.vertex_node[p.mesh.frame_to_welded[v]], node.id);
    }
    if (!node.region_vertices.empty()) {
      const Vec3 centre = sum / static_cast<double>(node.region_vertices.size());
      EXPECT_LT((centre - node.base_position).norm(), 1e-9);
      EXPECT_LT((node.poses[0].position - node.base_position).norm(), 1e-12);
    }
  }
  size_t listed = 0;
  for (size_t v = 0; v < seen.size(); ++v) {
    EXPECT_LE(seen[v], 1) << "vertex " << v;
    listed += seen[v];
  }
  EXPECT_GT(listed, original);  // the seam copies are in
  EXPECT_EQ(listed, frame.positions.size());
}

TEST(Tracker, StillFrameStaysStill) {
  const Prepared p = Prepare(MakeStarFigure(4));
  Tracker tracker;
  for (int t = 0; t < 4; ++t) ASSERT_TRUE(tracker.Push(t, p.mesh, p.mu, p.graph).ok());
  const double diag = Diagonal(p.frame_positions);
  for (const NodeTrack& node : tracker.current().nodes)
    for (const NodePose& pose : node.poses) {
      EXPECT_EQ(pose.status, TrackStatus::kMatched);
      EXPECT_LT((pose.position - node.base_position).norm(), 1e-3 * diag);
      EXPECT_LT(pose.rotation.angularDistance(Eigen::Quaterniond::Identity()), 1e-2);
    }
}

TEST(Tracker, RigidMotionIsRecovered) {
  // The figure turns by 8° a frame and moves by 2% of its size: every node
  // follows, with the rotation of the whole.
  Frame frame = MakeStarFigure(4);
  const double diag = Diagonal(frame.positions);
  const Eigen::AngleAxisd step(8.0 * M_PI / 180.0, Vec3(0.2, 1.0, 0.1).normalized());
  const Vec3 shift = Vec3(0.02, 0.0, 0.01) * diag;
  Tracker tracker;
  std::vector<Vec3> base = frame.positions;
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
  for (int f = 0; f < 6; ++f) {
    Frame moved = frame;
    TransformPositions(moved, R, t, 1.0);
    const Prepared p = Prepare(moved);
    ASSERT_TRUE(tracker.Push(f, p.mesh, p.mu, p.graph).ok());
    const TrackSegment& seg = tracker.current();
    int confident = 0;
    for (const NodeTrack& node : seg.nodes) {
      const NodePose& pose = node.poses.back();
      EXPECT_EQ(pose.status, TrackStatus::kMatched) << "frame " << f << " node " << node.id;
      EXPECT_LT((pose.position - (R * node.base_position + t)).norm(), 0.005 * diag)
          << "frame " << f << " node " << node.id;
      // A ring of a limb does not show its twist (confidence low); the
      // prediction keeps it, so every rotation is close, confident ones closer.
      const double angle = pose.rotation.angularDistance(Eigen::Quaterniond(R));
      EXPECT_LT(angle, 0.1) << "frame " << f << " node " << node.id;
      if (pose.rotation_confidence > 0.5) {
        ++confident;
        EXPECT_LT(angle, 0.03) << "frame " << f << " node " << node.id;
      }
    }
    EXPECT_GT(confident, static_cast<int>(seg.nodes.size()) / 4) << "frame " << f;
    R = step.toRotationMatrix() * R;
    t = step.toRotationMatrix() * t + shift;
  }
}

TEST(Tracker, SegmentRuleStartsANewBase) {
  // A figure, then the figure far away (every node loses its match): after
  // more than segment_bad_frames such frames, that frame starts a segment.
  Frame frame = MakeStarFigure(3);
  const Prepared here = Prepare(frame);
  TransformPositions(frame, Mat3::Identity(), Vec3(50, 0, 0), 1.0);
  const Prepared away = Prepare(frame);
  TrackerOptions options;
  options.segment_predicted_share = 0.3;
  options.segment_bad_frames = 1;
  Tracker tracker(options);
  ASSERT_TRUE(tracker.Push(0, here.mesh, here.mu, here.graph).ok());
  for (int t = 1; t <= 4; ++t) ASSERT_TRUE(tracker.Push(t, away.mesh, away.mu, away.graph).ok());
  auto segments = tracker.TakeClosedSegments();
  ASSERT_EQ(segments.size(), 1u);
  EXPECT_TRUE(tracker.TakeClosedSegments().empty());
  for (TrackSegment& s : tracker.Finish()) segments.push_back(std::move(s));
  ASSERT_EQ(segments.size(), 2u);
  EXPECT_EQ(segments[0].first_frame, 0);
  EXPECT_EQ(segments[0].last_frame, 1);
  for (const NodeTrack& node : segments[0].nodes) {
    ASSERT_EQ(node.poses.size(), 2u);
    EXPECT_EQ(node.poses[1].status, TrackStatus::kPredicted);
  }
  EXPECT_EQ(segments[1].first_frame, 2);
  EXPECT_EQ(segments[1].base_frame, 2);
  EXPECT_EQ(segments[1].last_frame, 4);
  EXPECT_EQ(segments[1].predicted_node_frames(), 0u);
}

// --- A hand touching the body: the generated figure's left hand moves onto
// the left hip and off again. Remeshed, the surfaces merge during the contact
// (genus 0 -> 1): the hand's terminal node disappears and comes back.
void CheckContact(bool remesh) {
  SynthOptions options;
  options.frames = 60;
  options.triangles = 10000;
  options.contact = true;
  options.remesh = remesh;
  auto generator = FigureGenerator::Create(options);
  ASSERT_TRUE(generator.ok()) << generator.status().ToString();
  Tracker tracker;
  std::vector<FigureTruth> truth;
  std::vector<double> diagonal;
  int hand = -1;
  for (int t = 0; t < options.frames; ++t) {
    auto made = generator->MakeFrame(t);
    ASSERT_TRUE(made.ok()) << made.status().ToString();
    const Prepared p = Prepare(made->frame);
    ASSERT_TRUE(tracker.Push(t, p.mesh, p.mu, p.graph).ok());
    truth.push_back(made->truth);
    diagonal.push_back(Diagonal(made->frame.positions));
    if (t == 0) {
      // The hand's node: the one whose region holds the vertex nearest to the
      // hand's centre.
      double best = 1e300;
      uint32_t nearest = 0;
      for (uint32_t v = 0; v < made->frame.positions.size(); ++v) {
        const double d = (made->frame.positions[v] - made->truth.hand_left).squaredNorm();
        if (d < best) best = d, nearest = v;
      }
      hand = static_cast<int>(p.graph.vertex_node[p.mesh.frame_to_welded[nearest]]);
    }
  }
  const auto segments = tracker.Finish();
  ASSERT_EQ(segments.size(), 1u);
  ASSERT_GE(hand, 0);
  const NodeTrack& track = segments[0].nodes[hand];
  int contact_first = -1, contact_last = -1;
  for (int t = 0; t < options.frames; ++t)
    if (truth[t].contact > 0) contact_last = t, contact_first = contact_first < 0 ? t : contact_first;
  ASSERT_GT(contact_first, 0);
  ASSERT_LT(contact_last + 3, options.frames);
  double worst = 0;
  for (int t = 0; t < options.frames; ++t) {
    const Vec3 moved = track.poses[t].position - track.poses[0].position;
    const Vec3 truth_moved = truth[t].hand_left - truth[0].hand_left;
    const double error = (moved - truth_moved).norm() / diagonal[t];
    worst = std::max(worst, error);
    EXPECT_LT(error, 0.03) << "frame " << t << " (contact " << truth[t].contact << ")";
  }
  // Matched again within two frames of the separation, and from then on.
  for (int t = contact_last + 3; t < options.frames; ++t)
    EXPECT_EQ(track.poses[t].status, TrackStatus::kMatched) << "frame " << t;
  std::printf("[ contact %s ] hand node %d: worst %.2f%% of the diagonal over %d frames (contact %d..%d)\n",
              remesh ? "remeshed" : "consistent", hand, 100 * worst, options.frames, contact_first, contact_last);
}

TEST(TrackerContact, ConsistentFigure) { CheckContact(false); }
TEST(TrackerContact, RemeshedFigureTopologyChange) { CheckContact(true); }

// --- Ground truth on the shared sequences (issue 3): the project's own
// measurement of tracking. All 60 frames of each sequence, R = 4.
struct Target {
  const char* tracked;
  const char* truth;
  double mean, p95;  // % of the bounding-box diagonal
};

void CheckAgainstTruth(const Target& target) {
  const std::string dir = test::SharedSequenceDir(target.tracked);
  const std::string truth_dir = test::SharedSequenceDir(target.truth);
  if (dir.empty() || truth_dir.empty()) GTEST_SKIP() << "shared data not found: " << target.tracked;
  auto files = ListFrames(dir);
  auto truth_files = ListFrames(truth_dir);
  ASSERT_TRUE(files.ok() && truth_files.ok());
  ASSERT_LE(files->size(), truth_files->size());
  const bool remeshed = std::string(target.tracked) != target.truth;
  Tracker tracker;
  std::vector<std::vector<Vec3>> truth;
  std::vector<Vec3> tracked_base;
  for (size_t t = 0; t < files->size(); ++t) {
    auto frame = ReadFrame((*files)[t]);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    const Prepared p = Prepare(*frame);
    ASSERT_TRUE(tracker.Push(static_cast<int>(t), p.mesh, p.mu, p.graph).ok());
    if (t == 0 && remeshed) tracked_base = frame->positions;
    if (remeshed) {
      auto truth_frame = ReadFrame((*truth_files)[t]);
      ASSERT_TRUE(truth_frame.ok()) << truth_frame.status().ToString();
      truth.push_back(std::move(truth_frame->positions));
    } else {
      truth.push_back(frame->positions);
    }
  }
  const TrackerStats stats = tracker.stats();
  const auto segments = tracker.Finish();
  ASSERT_EQ(segments.size(), 1u) << target.tracked << ": one segment expected";
  const TrackingError e = MeasureTrackingError(segments[0], tracked_base, truth);
  std::printf("[ truth ] %-20s frames %zu nodes %zu: mean %.2f%% p95 %.2f%% max %.2f%%, predicted %.2f%% "
              "(targets %.1f / %.1f), tracking %.2f ms/frame\n",
              target.tracked, files->size(), segments[0].nodes.size(), e.mean, e.p95, e.max,
              100 * e.predicted_share(), target.mean, target.p95,
              (stats.match_ms + stats.refine_ms) / std::max<size_t>(1, stats.frames - 1));
  EXPECT_GT(e.node_frames, segments[0].nodes.size() * (files->size() - 1) * 9 / 10);
  EXPECT_LE(e.mean, target.mean) << target.tracked;
  EXPECT_LE(e.p95, target.p95) << target.tracked;
  EXPECT_LE(e.predicted_share(), 0.10) << target.tracked;
}

TEST(TrackingTruth, Samba) { CheckAgainstTruth({"samba", "samba", 1.0, 3.0}); }
TEST(TrackingTruth, CesiumManWalk) { CheckAgainstTruth({"cesiumman_walk", "cesiumman_walk", 2.0, 6.0}); }
TEST(TrackingTruth, SambaRemeshed) { CheckAgainstTruth({"samba_tvm", "samba", 2.0, 6.0}); }
TEST(TrackingTruth, CesiumManWalkRemeshed) {
  CheckAgainstTruth({"cesiumman_walk_tvm", "cesiumman_walk", 3.0, 10.0});
}

TEST(MeasureTrackingError, ExactTrackHasNoError) {
  // A track that is the truth itself: zero error; a constant offset too
  // (only motion counts).
  TrackSegment seg;
  seg.first_frame = seg.base_frame = 0;
  seg.last_frame = 2;
  NodeTrack node;
  node.region_vertices = {0, 1};
  std::vector<std::vector<Vec3>> truth = {{Vec3(0, 0, 0), Vec3(1, 0, 0)},
                                          {Vec3(0, 1, 0), Vec3(1, 1, 0)},
                                          {Vec3(0, 2, 0), Vec3(1, 2, 0)}};
  for (int t = 0; t < 3; ++t) {
    NodePose p;
    p.position = Vec3(5, 5 + t, 5);
    node.poses.push_back(p);
  }
  seg.nodes.push_back(node);
  TrackingError e = MeasureTrackingError(seg, {}, truth);
  EXPECT_EQ(e.node_frames, 2u);
  EXPECT_NEAR(e.mean, 0.0, 1e-12);
  // Off by 0.1 in x at frame 2: diagonal of frame 2 is hypot(1, 0) = 1 -> 10%.
  seg.nodes[0].poses[2].position.x() += 0.1;
  seg.nodes[0].poses[2].status = TrackStatus::kPredicted;
  e = MeasureTrackingError(seg, {}, truth);
  EXPECT_NEAR(e.max, 10.0, 1e-9);
  EXPECT_EQ(e.predicted, 1u);
  EXPECT_EQ(e.total, 2u);
}

}  // namespace
}  // namespace amrg

// amrg-track FRAMES_DIR [--levels R] [--json FILE] [--ply-dir DIR] [--truth DIR]
//
// Tracks the finest-level nodes of the aMRG through a sequence (DESIGN.md
// stage 5, docs/TRACKING.md): frames are read, cleaned, given μ and a graph,
// and pushed to the tracker one at a time. Prints a summary (frames,
// segments, nodes, share of node-frames predicted, time per frame); writes
// the tracks as JSON and, per frame, the graph's node positions and edges as
// a PLY to look at over the mesh. With --truth (a sequence with consistent
// connectivity and the same poses) the tracking error against it is printed.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/reeb_graph.h"
#include "amrg/tracking.h"
#include "cli_common.h"

namespace fs = std::filesystem;

namespace {

using namespace amrg;
using nlohmann::json;

json SegmentJson(const TrackSegment& seg) {
  json nodes = json::array();
  for (const NodeTrack& node : seg.nodes) {
    json positions = json::array(), status = json::array(), rotations = json::array(), confidence = json::array();
    for (const NodePose& p : node.poses) {
      positions.push_back({p.position.x(), p.position.y(), p.position.z()});
      status.push_back(TrackStatusName(p.status));
      rotations.push_back({p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z()});
      confidence.push_back(p.rotation_confidence);
    }
    nodes.push_back({{"id", node.id},
                     {"interval", node.interval},
                     {"neighbors", node.neighbors},
                     {"region_vertices", node.region_vertices},
                     {"positions", std::move(positions)},
                     {"status", std::move(status)},
                     {"rotations", std::move(rotations)},
                     {"rotation_confidence", std::move(confidence)}});
  }
  return {{"first", seg.first_frame}, {"last", seg.last_frame}, {"base_frame", seg.base_frame},
          {"levels", seg.levels},     {"nodes", std::move(nodes)}};
}

// ASCII PLY: one vertex per node (green matched, red predicted) and the base
// graph's edges.
std::string PosePly(const TrackSegment& seg, int frame) {
  const size_t t = static_cast<size_t>(frame - seg.first_frame);
  size_t edges = 0;
  for (const NodeTrack& node : seg.nodes)
    for (uint32_t m : node.neighbors) edges += m > node.id;
  std::ostringstream out;
  out.precision(9);
  out << "ply\nformat ascii 1.0\ncomment amrg-track: frame " << frame << ", segment base frame " << seg.base_frame
      << "; node positions (green matched, red predicted) and graph edges\n"
      << "element vertex " << seg.nodes.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element edge " << edges << "\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  for (const NodeTrack& node : seg.nodes) {
    const NodePose& p = node.poses[t];
    const bool matched = p.status == TrackStatus::kMatched;
    out << p.position.x() << ' ' << p.position.y() << ' ' << p.position.z() << ' ' << (matched ? "40 200 60" : "230 40 40")
        << '\n';
  }
  for (const NodeTrack& node : seg.nodes)
    for (uint32_t m : node.neighbors)
      if (m > node.id) out << node.id << ' ' << m << '\n';
  return out.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"amrg-track: topology matching and node tracking through a sequence (paper §4.1)"};
  cli::CommonOptions common;
  cli::AddCommonOptions(app, &common);
  std::string input, json_path, ply_dir, truth_dir;
  ReebOptions reeb;
  MuOptions mu_options;
  TrackerOptions tracker_options;
  bool no_refine = false;
  app.add_option("FRAMES_DIR", input, "directory of frames (OBJ/PLY, optionally .gz), natural order")
      ->required()->check(CLI::ExistingDirectory);
  app.add_option("--levels,-r", reeb.levels, "finest level R of the graph (2^R intervals of mu)")
      ->check(CLI::Range(1, 8))->capture_default_str();
  app.add_option("--json", json_path, "write the tracks as JSON");
  app.add_option("--ply-dir", ply_dir, "write track_NNNN.ply per frame: node positions and graph edges");
  app.add_option("--truth", truth_dir,
                 "sequence with consistent connectivity and the same poses: print the tracking error against it")
      ->check(CLI::ExistingDirectory);
  app.add_option("--base-points,-k", mu_options.base_points, "base points K for mu")
      ->check(CLI::Range(1, 4096))->capture_default_str();
  app.add_option("--segment-share", tracker_options.segment_predicted_share,
                 "segment rule: share of nodes predicted ...")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--segment-frames", tracker_options.segment_bad_frames,
                 "... in more than this many consecutive frames starts a new segment")
      ->check(CLI::Range(0, 100000))->capture_default_str();
  app.add_flag("--no-refine", no_refine, "plain node-to-node tracking (no registration of the base regions)");

  return cli::RunTool(argc, argv, app, [&]() -> Status {
    if (!json_path.empty()) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(json_path, common.force));
    if (!ply_dir.empty()) {
      if (fs::exists(ply_dir) && !fs::is_directory(ply_dir))
        return InvalidArgument(ply_dir + " exists and is not a directory");
      std::error_code ec;
      fs::create_directories(ply_dir, ec);
      if (ec) return IoError("cannot create " + ply_dir + ": " + ec.message());
    }
    mu_options.threads = common.threads;
    tracker_options.refine = !no_refine;
    AMRG_ASSIGN_OR_RETURN(const std::vector<std::string> frames, ListFrames(input));
    std::vector<std::string> truth_frames;
    if (!truth_dir.empty()) {
      AMRG_ASSIGN_OR_RETURN(truth_frames, ListFrames(truth_dir));
      if (truth_frames.size() < frames.size())
        return InvalidArgument("--truth " + truth_dir + " has " + std::to_string(truth_frames.size()) +
                               " frames, fewer than the " + std::to_string(frames.size()) + " tracked");
    }

    auto ply_path = [&](size_t t) {
      char name[64];
      std::snprintf(name, sizeof name, "track_%04zu.ply", t);
      return (fs::path(ply_dir) / name).string();
    };
    if (!ply_dir.empty())  // refuse before any work, not at frame t
      for (size_t t = 0; t < frames.size(); ++t) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(ply_path(t), common.force));

    Tracker tracker(tracker_options);
    cli::Progress progress("track", frames.size());
    double read_ms = 0, graph_ms = 0, track_ms = 0;
    std::vector<std::vector<Vec3>> truth;  // per frame, when --truth
    std::vector<std::vector<Vec3>> tracked_base;  // per segment: base frame positions
    bool consistent_truth = true;
    for (size_t t = 0; t < frames.size(); ++t) {
      cli::Timer timer;
      auto frame = ReadFrame(frames[t]);
      if (!frame.ok()) return frame.status();
      auto mesh = CleanFrame(*frame);
      if (!mesh.ok()) return Status(mesh.status().code(), frames[t] + ": " + mesh.status().message());
      read_ms += timer.Millis();
      timer.Reset();
      AMRG_ASSIGN_OR_RETURN(MuField mu, ComputeMu(*mesh, mu_options));
      AMRG_ASSIGN_OR_RETURN(ReebGraph graph, BuildReebGraph(*mesh, mu, reeb));
      graph_ms += timer.Millis();
      timer.Reset();
      const int segments_before = static_cast<int>(tracker.stats().segments);
      AMRG_RETURN_IF_ERROR(tracker.Push(static_cast<int>(t), *mesh, mu, graph));
      track_ms += timer.Millis();
      if (static_cast<int>(tracker.stats().segments) != segments_before) tracked_base.push_back(frame->positions);
      if (!truth_frames.empty()) {
        AMRG_ASSIGN_OR_RETURN(Frame truth_frame, ReadFrame(truth_frames[t]));
        if (truth_frame.positions.size() != frame->positions.size()) consistent_truth = false;
        truth.push_back(std::move(truth_frame.positions));
      }
      if (!ply_dir.empty())
        AMRG_RETURN_IF_ERROR(WriteFileAtomic(ply_path(t), PosePly(tracker.current(), static_cast<int>(t))));
      cli::Log(cli::LogLevel::kDetail, "frame %zu: %zu nodes in the graph, %.1f ms to track", t,
               graph.finest().nodes.size(), track_ms);
      progress.Update(t + 1);
    }
    progress.Finish();
    const TrackerStats stats = tracker.stats();
    const std::vector<TrackSegment> segments = tracker.Finish();

    size_t nodes = 0, node_frames = 0, predicted = 0;
    for (const TrackSegment& s : segments) {
      nodes += s.nodes.size();
      node_frames += s.nodes.size() * static_cast<size_t>(s.frame_count());
      predicted += s.predicted_node_frames();
    }
    const double T = static_cast<double>(frames.size());
    std::printf("%s: %zu frames, %zu segment%s, %zu tracked nodes (R = %d)\n", input.c_str(), frames.size(),
                segments.size(), segments.size() == 1 ? "" : "s", nodes, reeb.levels);
    for (const TrackSegment& s : segments)
      std::printf("  segment frames %d..%d: base frame %d, %zu nodes, %.1f%% node-frames predicted\n", s.first_frame,
                  s.last_frame, s.base_frame, s.nodes.size(),
                  100.0 * s.predicted_node_frames() / std::max<size_t>(1, s.nodes.size() * s.frame_count()));
    std::printf("predicted: %.2f%% of %zu node-frames (%zu lost matches, %zu rejected fits)\n",
                node_frames ? 100.0 * predicted / node_frames : 0.0, node_frames, stats.lost_matches,
                stats.rejected_fits);
    std::printf("time per frame: %.1f ms read+clean, %.1f ms mu+graph, %.2f ms matching+tracking "
                "(%.2f matching, %.2f tracking)\n",
                read_ms / T, graph_ms / T, track_ms / T, stats.match_ms / T, stats.refine_ms / T);
    if (!truth.empty()) {
      std::vector<double> all;
      size_t measured_predicted = 0, measured_total = 0;
      for (size_t i = 0; i < segments.size(); ++i) {
        const TrackSegment& s = segments[i];
        std::vector<std::vector<Vec3>> seg_truth(truth.begin() + s.first_frame, truth.begin() + s.last_frame + 1);
        // Region vertices index the tracked base frame; map them onto the
        // truth by nearest vertex unless both have the same vertex list.
        const std::vector<Vec3> none;
        const TrackingError e = MeasureTrackingError(s, consistent_truth ? none : tracked_base[i], seg_truth);
        all.insert(all.end(), e.errors.begin(), e.errors.end());
        measured_predicted += e.predicted;
        measured_total += e.total;
      }
      std::sort(all.begin(), all.end());
      double mean = 0;
      for (double x : all) mean += x;
      mean = all.empty() ? 0.0 : mean / all.size();
      // Nearest-rank 95th percentile, as MeasureTrackingError.
      const double p95 =
          all.empty() ? 0.0 : all[static_cast<size_t>(std::ceil(0.95 * static_cast<double>(all.size()))) - 1];
      std::printf("tracking error vs %s (%% of the bounding-box diagonal, %zu node-frames): mean %.2f, p95 %.2f, "
                  "max %.2f\n",
                  truth_dir.c_str(), all.size(), mean, p95, all.empty() ? 0.0 : all.back());
    }
    if (!json_path.empty()) {
      json segs = json::array();
      for (const TrackSegment& s : segments) segs.push_back(SegmentJson(s));
      AMRG_RETURN_IF_ERROR(cli::WriteJsonFile(json_path, {{"frames", frames.size()}, {"segments", std::move(segs)}}));
    }
    return Status::Ok();
  });
}

// amrg-encode FRAMES_DIR -o OUT.amrg [--max-error E | --pose-only] [--levels R] [--base-points K] [--report FILE.json]
//             [--threads N] [--force] [-q|-v] [--position-bits B] [--track-step S]
//             [--gltf OUT.glb]   (also export what a decoder of OUT.amrg sees as glTF)
//             [--frames A:B] [--segment-every N]   (a chunk of the directory, for amrg-cat)
//
// Encodes a frames directory into one .amrg file and prints a summary.
#include <cstdio>
#include <filesystem>

#include "amrg/codec.h"
#include "amrg/gltf.h"
#include "amrg/io.h"
#include "amrg/texture.h"
#include "cli_common.h"

namespace {

// Per frame: the error the encoder measured on its own decode (null where
// it measured none) and the bytes of the frame's corrections.
nlohmann::json FrameQualityJson(const amrg::EncodeReport& rep) {
  nlohmann::json frames = nlohmann::json::array();
  for (const amrg::FrameQuality& q : rep.frame_quality)
    frames.push_back({{"max_error_pct", q.max_error_pct >= 0 ? nlohmann::json(q.max_error_pct) : nlohmann::json(nullptr)},
                      {"measured", q.max_error_pct < 0 ? "no"
                                   : q.proven   ? (q.within_bound ? "proven within the bound" : "not proven within the bound")
                                   : q.sampled  ? "sampled Hausdorff"
                                   : q.keyframe ? "keyframe vertex distance"
                                                : "vertex distance"},
                      {"correction_bytes", q.correction_bytes}, {"patch_bytes", q.patch_bytes}});
  return frames;
}

void PrintErrorSummary(const amrg::EncodeReport& rep, const amrg::EncoderOptions& options) {
  struct Worst {
    size_t frames = 0, frame = 0, over = 0, correction_bytes = 0;
    double value = -1;
  } consistent, tracked, proven, keyframes;
  for (size_t t = 0; t < rep.frame_quality.size(); ++t) {
    const amrg::FrameQuality& q = rep.frame_quality[t];
    if (q.max_error_pct < 0) continue;
    Worst& w = q.proven ? proven : q.sampled ? tracked : q.keyframe ? keyframes : consistent;
    ++w.frames;
    w.correction_bytes += q.correction_bytes;
    if (q.max_error_pct > w.value) w.value = q.max_error_pct, w.frame = t;
    if (!options.pose_only && (q.proven ? !q.within_bound : q.max_error_pct > options.max_error_pct)) ++w.over;
  }
  char bound[64];
  if (options.pose_only)
    std::snprintf(bound, sizeof bound, "pose only");
  else
    std::snprintf(bound, sizeof bound, "bound %g %%", options.max_error_pct);
  if (consistent.frames)
    std::printf("error (%s): consistent frames: largest vertex distance %.4f %% of the diagonal (frame %zu, %zu "
                "frames)%s\n",
                bound, consistent.value, consistent.frame, consistent.frames,
                options.pose_only ? ""
                                  : (", corrections " +
                                     std::to_string(rep.consistent_vertex_frames
                                                        ? 8.0 * consistent.correction_bytes / double(rep.consistent_vertex_frames)
                                                        : 0.0)
                                         .substr(0, 5) +
                                     " bits per vertex per frame")
                                        .c_str());
  if (keyframes.frames)
    std::printf("error (%s): remeshed keyframes: largest vertex distance %.4f %% of the diagonal (frame %zu, %zu "
                "frames; quantised to the bound, faces as the input's)\n",
                bound, keyframes.value, keyframes.frame, keyframes.frames);
  if (tracked.frames)  // sampled: pose-only encodes (with corrections every remeshed frame is proven)
    std::printf("error (%s): remeshed frames: Hausdorff up to %.4f %% of the diagonal (frame %zu, %zu frames, sampled; "
                "the pose layer alone)\n",
                bound, tracked.value, tracked.frame, tracked.frames);
  if (proven.frames)
    std::printf("error (%s): remeshed frames: every point of both surfaces proven within the bound in %zu of %zu "
                "frames; largest distance measured %.4f %% of the diagonal (frame %zu)\n",
                bound, proven.frames - proven.over, proven.frames, proven.value, proven.frame);
  // A frame not proven within the bound restarts its segment: this is
  // --allow-misses, or a keyframe that no quantisation proved either.
  if (proven.over)
    amrg::cli::Log(amrg::cli::LogLevel::kWarning,
                   "%zu of %zu remeshed frames are not proven within the bound (%g %%): some point of one surface may "
                   "be farther from the other (docs/RECONSTRUCTION.md)", proven.over, proven.frames,
                   options.max_error_pct);
  if (consistent.over)  // never: the closed loop guarantees the bound (the encoder checks its own decode)
    amrg::cli::Log(amrg::cli::LogLevel::kWarning, "%zu consistent frames exceed the bound", consistent.over);
  if (keyframes.over)  // never: a keyframe is quantised to the bound or corrected and measured
    amrg::cli::Log(amrg::cli::LogLevel::kWarning, "%zu remeshed keyframes exceed the bound", keyframes.over);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace amrg;
  CLI::App app{"amrg-encode: encode a mesh sequence (OBJ/PLY frames) into one .amrg file"};
  cli::CommonOptions common;
  cli::AddCommonOptions(app, &common);
  std::string input, output, report_path, gltf;
  EncoderOptions options;
  app.add_option("FRAMES_DIR", input, "directory of frames (natural order)")->required()->check(CLI::ExistingDirectory);
  app.add_option("-o,--output", output, "output .amrg file")->required();
  app.add_option("--max-error,-e", options.max_error_pct,
                 "error bound in % of each frame's bbox diagonal: every decoded frame of a consistent-connectivity "
                 "sequence is within it of its input (per vertex, so Hausdorff too); corrections are stored to meet it; "
                 "a remeshed frame not proven within it gets a local patch or starts a new segment; below 0.25 a remeshed frame alone "
                 "in its segment (a keyframe) is quantised so that every vertex is within it, faces as the input's")
      ->check(CLI::Range(1e-4, 100.0))->capture_default_str();
  app.add_flag("--pose-only", options.pose_only, "no corrections: the pose layer alone (the paper's mode, smallest files)");
  app.add_option("--tangent-step-ratio", options.tangent_step_ratio,
                 "corrections of consistent input: tangential step / normal step (same bound; > 1 favours the surface "
                 "distance; 0 = by the bound: 3 at --max-error 0.25 and more, else 2)")
      ->check(CLI::Range(0.0, 10.0))->capture_default_str();
  app.add_option("--stickiness", options.correction_stickiness,
                 "corrections: quantisation grid this many times finer than the bound needs; a value keeps its "
                 "prediction while within the bound (1 = plain rounding; 0 = by the bound: 2 for consistent input "
                 "at --max-error 0.25 and more, else 1). Remeshed input, whose frames are proven within the bound: "
                 "a normal step of about a third of it and a value kept while within 0.8 steps, both scaled by this")
      ->check(CLI::Range(0.0, 16.0))->capture_default_str();
  app.add_option("--subdivide", options.subdivision_levels,
                 "remeshed input: the corrections move the base mesh subdivided this many times (midpoints, each "
                 "level 4x the triangles, at most 2) onto each tracked frame's surface, so that the surface between "
                 "the corrected vertices follows the frame's more closely; 0 = the base mesh itself")
      ->check(CLI::Range(0, 2))->capture_default_str();
  app.add_flag("--slack-per-vertex", options.correction_slack_per_vertex,
               "corrections (consistent input): a vertex's three components share the bound instead of a box each; "
               "smaller files at the same bound, the errors nearer it (higher RMS at equal bytes)");
  bool allow_misses = false;
  app.add_flag("--store-binding", options.store_binding,
               "store each segment's skin binding instead of letting the decoder derive it: the same decoded frames, "
               "about 5 bytes more per base vertex, a faster decode of short files");
  app.add_flag("--allow-misses", allow_misses,
               "remeshed frames: keep the segments as tracked where frames miss the bound (smaller files; the misses "
               "are reported)");
  bool no_patches = false;
  app.add_flag("--no-patches", no_patches,
               "remeshed frames that miss the bound start a new segment instead of keeping theirs with a local patch "
               "(format 1.8: the decoded triangles beyond the bound replaced by the input's own)");
  app.add_option("--measure-samples", options.tracked_error_samples,
                 "pose-only remeshed frames: samples per surface for the encoder's own Hausdorff measurement in the "
                 "report, on top of every vertex, triangle centroid and edge midpoint; 0 = those frames not measured (a "
                 "warning says how many). With corrections every remeshed frame is proven within the bound instead, "
                 "whatever this says")
      ->capture_default_str();
  app.add_option("--levels,-r", options.reeb.levels, "finest Reeb graph level R")->check(CLI::Range(1, 8))->capture_default_str();
  app.add_option("--base-points,-k", options.mu.base_points, "base points K for mu")->check(CLI::Range(4, 4096))->capture_default_str();
  app.add_option("--position-bits", options.base_mesh.position_bits, "base mesh position quantisation bits")
      ->check(CLI::Range(8, 24))->capture_default_str();
  app.add_option("--uv-bits", options.uv_bits,
                 "texture coordinate quantisation bits (0 = by the texture: a step of about one texel, each UV "
                 "within half a texel; 12 without a texture image)")
      ->check(CLI::Range(0, 30))->capture_default_str();
  app.add_option("--track-step", options.track_step_share,
                 "track quantisation step, share of the bbox diagonal; 0 = 1e-4, or with corrections 8 % of the bound "
                 "where that is coarser")
      ->check(CLI::Range(0.0, 1e-2))->capture_default_str();
  app.add_option("--segment-share", options.tracker.segment_predicted_share,
                 "a new segment starts when more than this share of nodes is predicted ...")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--segment-frames", options.tracker.segment_bad_frames, "... for more than this many frames")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--fps", options.fps, "frames per second to record (0 = unknown)")->check(CLI::Range(0.0, 1000.0));
  app.add_option("--texture-quality", options.texture_quality,
                 "0: store the texture as given; 1..100: transcode it to JPEG at that quality")
      ->check(CLI::Range(0, 100))->capture_default_str();
  std::string range;
  app.add_option("--frames", range,
                 "encode frames A:B of the directory only (inclusive, 0-based; a chunk for amrg-cat, docs/CHUNKS.md)");
  app.add_option("--segment-every", options.segment_every,
                 "start a segment at every frame whose index is a multiple of N: a keyframe interval, which bounds "
                 "memory and seeking (0 = only where the content asks)")
      ->capture_default_str();
  app.add_option("--report", report_path, "write a JSON report");
  app.add_option("--gltf", gltf, "also write the decoded sequence as one animated, skinned .glb (docs/GLTF.md)");
  GltfOptions gltf_options;
  cli::AddGltfOptions(app, &gltf_options);

  return cli::RunTool(argc, argv, app, [&]() -> Status {
    AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(output, common.force));
    if (!report_path.empty()) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(report_path, common.force));
    if (!gltf.empty()) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(gltf, common.force));
    if (!range.empty())
      AMRG_RETURN_IF_ERROR(cli::ParseFrameRange("--frames", range, &options.first_frame, &options.last_frame));
    if (!range.empty() && options.segment_every > 0 && options.first_frame % options.segment_every != 0)
      cli::Log(cli::LogLevel::kWarning,
               "--frames starts at %u, not a multiple of --segment-every %u: the joined chunks will decode the same "
               "but not be the bytes of a one-process encode (docs/CHUNKS.md)",
               options.first_frame, options.segment_every);
    options.mu.threads = common.threads;
    options.restart_where_bound_missed = !allow_misses;
    options.local_patches = !no_patches;
    std::unique_ptr<cli::Progress> progress;
    options.progress = [&](size_t done, size_t total) {
      if (!progress) progress = std::make_unique<cli::Progress>("encode", total);
      progress->Update(done);
    };
    cli::Timer timer;
    EncodeReport rep;
    AMRG_RETURN_IF_ERROR(EncodeToFile(input, output, options, &rep));
    if (progress) progress->Finish();
    for (const std::string& w : rep.warnings) cli::Log(cli::LogLevel::kWarning, "%s", w.c_str());
    const double seconds = timer.Seconds();
    const size_t geometry = rep.bytes_total - rep.bytes_texture;
    const std::string chunk = range.empty() ? std::string()
                                            : " (frames " + std::to_string(options.first_frame) + ".." +
                                                  std::to_string(options.last_frame) + " of the directory)";
    std::printf("%s: %zu frames%s, %zu segments, %zu nodes, %.1f%% node-frames predicted\n", output.c_str(), rep.frames,
                chunk.c_str(), rep.segments, rep.nodes,
                rep.node_frames ? 100.0 * rep.predicted_node_frames / rep.node_frames : 0.0);
    if (rep.consistent_segments)
      std::printf("connectivity: consistent in %zu of %zu frames (%zu segment(s)): node motion fitted to the vertices, "
                  "mu and graph on base frames only; decoded frames keep the input's vertex order, faces and UVs\n",
                  rep.consistent_frames, rep.frames, rep.consistent_segments);
    else
      std::printf("connectivity: remeshed (no two consecutive frames share vertices and faces): nodes tracked\n");
    if (rep.bound_restarts)
      std::printf("restarts: %zu remeshed frame(s) started a segment: with corrections they missed the bound in the "
                  "segment they were tracked in (--allow-misses keeps those segments)\n", rep.bound_restarts);
    if (rep.shape_cuts)
      std::printf("scene cuts: %zu remeshed frame(s) started a segment: their surface area differs by more than 25 %% "
                  "from their segment's base frame\n", rep.shape_cuts);
    if (rep.patched_frames)
      std::printf("patches: %zu remeshed frame(s) that missed the bound kept their segment with a local patch "
                  "(%zu B; --no-patches restarts there instead)\n", rep.patched_frames, rep.bytes_patches);
    std::printf("bytes: %zu total = base mesh %zu + texture %zu + binding %zu + tracks %zu + graph %zu + "
                "corrections %zu + patches %zu + framing %zu\n",
                rep.bytes_total, rep.bytes_base_mesh, rep.bytes_texture, rep.bytes_binding, rep.bytes_tracks,
                rep.bytes_graph, rep.bytes_corrections, rep.bytes_patches,
                rep.bytes_total - rep.bytes_base_mesh - rep.bytes_texture - rep.bytes_binding - rep.bytes_tracks -
                    rep.bytes_graph - rep.bytes_corrections - rep.bytes_patches);
    PrintErrorSummary(rep, options);
    std::printf("ratio: %.1f x input (%llu B), %.1f x canonical (%llu B); without texture %.1f x input\n",
                double(rep.input_bytes) / rep.bytes_total, (unsigned long long)rep.input_bytes,
                double(rep.canonical_bytes) / rep.bytes_total, (unsigned long long)rep.canonical_bytes,
                geometry ? double(rep.input_bytes) / geometry : 0.0);
    std::printf("time: read %.2f s, clean %.2f s, mu %.2f s, graph %.2f s, track %.2f s, pack %.2f s; %.1f ms/frame\n",
                rep.t_read, rep.t_clean, rep.t_mu, rep.t_graph, rep.t_track, rep.t_pack,
                rep.frames ? 1000.0 * seconds / rep.frames : 0.0);
    if (rep.bytes_texture)
      std::printf("texture: %d x %d, %zu bytes\n", rep.texture_width, rep.texture_height, rep.bytes_texture);
    if (rep.uv_bits > 0) std::printf("texture coordinates: %d bits\n", rep.uv_bits);
    if (rep.duplicated_vertices || rep.degenerate_faces || rep.nonfinite_vertices || rep.tiny_components)
      std::printf("repairs: %zu duplicated (non-manifold) vertices, %zu degenerate faces, %zu non-finite vertices, "
                  "%zu tiny components\n",
                  rep.duplicated_vertices, rep.degenerate_faces, rep.nonfinite_vertices, rep.tiny_components);
    if (!report_path.empty()) {
      nlohmann::json j = {
          {"frames", rep.frames}, {"first_frame", options.first_frame}, {"segments", rep.segments}, {"nodes", rep.nodes},
          {"predicted_node_frames", rep.predicted_node_frames}, {"node_frames", rep.node_frames},
          {"consistent_segments", rep.consistent_segments}, {"consistent_frames", rep.consistent_frames},
          {"shape_cuts", rep.shape_cuts}, {"bound_restarts", rep.bound_restarts}, {"analysed_frames", rep.analysed_frames},
          {"input_bytes", rep.input_bytes}, {"canonical_bytes", rep.canonical_bytes}, {"warnings", rep.warnings},
          {"bytes", {{"total", rep.bytes_total}, {"base_mesh", rep.bytes_base_mesh}, {"texture", rep.bytes_texture},
                     {"binding", rep.bytes_binding}, {"tracks", rep.bytes_tracks}, {"graph", rep.bytes_graph},
                     {"corrections", rep.bytes_corrections}, {"patches", rep.bytes_patches}}},
          {"patched_frames", rep.patched_frames},
          {"max_error_pct", options.pose_only ? nlohmann::json(nullptr) : nlohmann::json(options.max_error_pct)},
          {"pose_only", options.pose_only},
          {"uv_bits", rep.uv_bits},
          {"frame_quality", FrameQualityJson(rep)},
          {"ratio_input", double(rep.input_bytes) / rep.bytes_total},
          {"ratio_canonical", double(rep.canonical_bytes) / rep.bytes_total},
          {"seconds", {{"read", rep.t_read}, {"clean", rep.t_clean}, {"mu", rep.t_mu}, {"graph", rep.t_graph},
                       {"track", rep.t_track}, {"pack", rep.t_pack}, {"measure", rep.t_measure}, {"total", seconds}}}};
      AMRG_RETURN_IF_ERROR(cli::WriteJsonFile(report_path, j));
    }
    if (!gltf.empty()) {
      cli::Timer gltf_timer;
      GltfReport gltf_report;
      gltf_options.texture_to_jpeg = [](const EncodedTexture& t) {
        return TranscodeTextureBytesToJpeg(t.bytes, t.file_name, 90);
      };
      AMRG_ASSIGN_OR_RETURN(std::string bytes, ReadFileMaybeGzip(output));
      AMRG_ASSIGN_OR_RETURN(std::string glb, ExportGltfFromContainer(bytes, gltf_options, &gltf_report));
      AMRG_RETURN_IF_ERROR(cli::WriteGltfAndReport(gltf, glb, gltf_report, gltf_timer.Seconds()));
    }
    return Status::Ok();
  });
}

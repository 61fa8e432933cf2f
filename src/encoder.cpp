// The encoder: read → (consistent connectivity? fit node motion to the
// vertices : clean → μ → graph → track), streaming, one frame at a time →
// per segment: canonical base mesh, graph description, quantised tracks.
// See include/amrg/codec.h.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <unordered_map>

#include <tbb/task_group.h>

#include "amrg/clean.h"
#include "amrg/codec.h"
#include "amrg/frame_patch.h"
#include "amrg/corrections.h"
#include "amrg/io.h"
#include "amrg/join.h"
#include "amrg/materials.h"
#include "amrg/metrics.h"
#include "amrg/subdivision.h"
#include "amrg/surface_corrections.h"
#include "amrg/texture.h"
#include "amrg/version.h"
#include "amrg/vertex_fit.h"
#include "consistent_segment.h"
#include "segment_packing.h"
#include "tracked_pass.h"

namespace amrg {

using namespace internal;  // the encoder's stages: segment_packing.h, consistent_segment.h, tracked_pass.h

namespace {

// "dir/frame_0003.obj.gz" → "frame_0003".
std::string FrameStem(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".gz", ".obj", ".ply", ".OBJ", ".PLY"})
    if (name.size() > std::strlen(ext) && name.compare(name.size() - std::strlen(ext), std::string::npos, ext) == 0)
      name.resize(name.size() - std::strlen(ext));
  return name;
}

std::string MediaType(const std::string& file_name) {
  std::string ext = std::filesystem::path(file_name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".png") return "image/png";
  return "";
}

// `largest_side`: the largest width or height of the textures stored so far.
StatusOr<EncodedTexture> StoreTexture(const std::string& path, const EncoderOptions& options, EncodeReport& rep,
                                      int& largest_side) {
  AMRG_ASSIGN_OR_RETURN(TextureInfo info, InspectTexture(path));
  rep.texture_width = info.width;
  rep.texture_height = info.height;
  largest_side = std::max({largest_side, info.width, info.height});
  auto bytes = options.texture_quality > 0 ? TranscodeTextureToJpeg(path, options.texture_quality)
                                           : ReadFileMaybeGzip(path);
  if (!bytes.ok()) return IoError("texture " + path + ": " + bytes.status().message());
  EncodedTexture tex;
  tex.file_name = std::filesystem::path(path).filename().string();
  if (options.texture_quality > 0) tex.file_name = std::filesystem::path(tex.file_name).replace_extension(".jpg").string();
  tex.media_type = MediaType(tex.file_name);
  tex.bytes = std::move(bytes).value();
  return tex;
}

// A first frame of several materials: every material, and every texture they
// name once (the first as TEXR, so that a 1.1 reader shows it), under
// distinct file names.
Status StoreMaterials(const Frame& frame, const EncoderOptions& options, EncodeReport& rep, EncodedSequence* seq,
                      int& largest_side) {
  std::vector<std::string> paths;
  int first_width = 0, first_height = 0;
  for (size_t i = 0; i < frame.materials.size(); ++i) {
    const Material& m = frame.materials[i];
    EncodedMaterial e;
    e.name = m.name.empty() ? "material" + std::to_string(i) : m.name;
    if (!m.texture_path.empty()) {
      auto it = std::find(paths.begin(), paths.end(), m.texture_path);
      e.texture = static_cast<uint32_t>(it - paths.begin());
      if (it == paths.end()) {
        AMRG_ASSIGN_OR_RETURN(EncodedTexture tex, StoreTexture(m.texture_path, options, rep, largest_side));
        const std::string stem = std::filesystem::path(tex.file_name).stem().string();
        const std::string ext = std::filesystem::path(tex.file_name).extension().string();
        auto taken = [&](const std::string& n) {
          return (seq->texture && seq->texture->file_name == n) ||
                 std::any_of(seq->extra_textures.begin(), seq->extra_textures.end(),
                             [&](const EncodedTexture& t) { return t.file_name == n; });
        };
        for (int k = 1; taken(tex.file_name); ++k) tex.file_name = stem + "_" + std::to_string(k) + ext;
        if (seq->texture) {
          rep.texture_width = first_width, rep.texture_height = first_height;  // the report names the first
          seq->extra_textures.push_back(std::move(tex));
        } else {
          first_width = rep.texture_width, first_height = rep.texture_height;
          seq->texture = std::move(tex);
        }
        paths.push_back(m.texture_path);
      }
    }
    seq->materials.push_back(std::move(e));
  }
  return Status::Ok();
}

// The base meshes' UV bits (EncoderOptions::uv_bits): the fewest with 2^bits
// at least the texels of the largest texture that the first frame's UV
// range spans, so that the step (range / (2^bits − 1)) is one texel or
// less to 0.1 % and every decoded UV is within half a texel of its input.
int UvBits(const Frame& first_frame, int largest_texture_side, const EncoderOptions& options) {
  if (options.uv_bits > 0) return options.uv_bits;
  if (largest_texture_side <= 0 || !first_frame.has_uvs()) return options.base_mesh.uv_bits;
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Vec2& uv : first_frame.uvs)
    if (uv.allFinite()) lo = lo.cwiseMin(uv), hi = hi.cwiseMax(uv);
  const double texels = std::max(hi.x() - lo.x(), hi.y() - lo.y()) * largest_texture_side;
  if (!(texels > 0) || !std::isfinite(texels)) return options.base_mesh.uv_bits;
  constexpr int kMinUvBits = 6, kMaxUvBits = 30;
  return std::clamp(static_cast<int>(std::ceil(std::log2(texels) - 1e-9)), kMinUvBits, kMaxUvBits);
}

}  // namespace

// Segmentation: a frame with the same connectivity as the frame before it
// starts (or continues) a consistent segment; any other frame goes to the
// tracker. Deciding needs one frame of lookahead: a frame waits as `pending`
// until the next one shows whether it is the base of a consistent run.
StatusOr<EncodedSequence> EncodeFramesToSink(const std::string& frames_dir, const EncoderOptions& requested,
                                             const SegmentSink& sink, EncodeReport* report) {
  // What the sequence's first frame decides (the UV bits) is set in a copy.
  EncoderOptions options = requested;
  EncodeReport local;
  EncodeReport& rep = report ? *report : local;
  rep = EncodeReport();
  AMRG_ASSIGN_OR_RETURN(std::vector<std::string> all_files, ListFrames(frames_dir));
  // A chunk (first_frame..last_frame): its own frames are 0..count-1 from
  // here on; `first` places them in the directory (segment starts, the record).
  const uint32_t first = options.first_frame;
  if (all_files.empty() || first > options.last_frame || first >= all_files.size() ||
      (options.last_frame != EncoderOptions::kLastFrame && options.last_frame >= all_files.size()))
    return InvalidArgument("frames " + std::to_string(first) + ":" +
                           (options.last_frame == EncoderOptions::kLastFrame ? std::string("end")
                                                                             : std::to_string(options.last_frame)) +
                           ": expected A:B with 0 <= A <= B < " + std::to_string(all_files.size()) + " (the frames of " +
                           frames_dir + ")");
  const size_t last = std::min<size_t>(options.last_frame, all_files.size() - 1);
  const std::vector<std::string> files(all_files.begin() + first, all_files.begin() + last + 1);

  EncodedSequence seq;
  seq.frame_count = static_cast<uint32_t>(files.size());
  seq.fps = options.fps;
  seq.encoder = std::string("amrg ") + kVersionString;
  SetSequenceFirstFrame(&seq, first);
  rep.frame_quality.assign(files.size(), FrameQuality());
  if (!options.pose_only && !(options.max_error_pct > 0 && options.max_error_pct <= 100))
    return InvalidArgument("max_error_pct must be in (0, 100], got " + std::to_string(options.max_error_pct));
  if (!(options.tangent_step_ratio == 0 || (options.tangent_step_ratio >= 0.1 && options.tangent_step_ratio <= 10)))
    return InvalidArgument("tangent_step_ratio must be 0 (by the bound) or in [0.1, 10]");
  if (!(options.correction_stickiness == 0 ||
        (options.correction_stickiness >= 1 && options.correction_stickiness <= 16)))
    return InvalidArgument("correction_stickiness must be 0 (by the bound) or in [1, 16]");

  // Each segment leaves as soon as it is closed: the encoder holds one at a time.
  auto emit = [&](EncodedSegment&& segment) -> Status {
    // --store-binding: the binding the decoder would derive, stored (a
    // consistent segment's Pack stores its own; one node derives at no cost).
    if (options.store_binding && segment.binding.vertices.empty() && segment.graph.nodes.size() > 1) {
      AMRG_ASSIGN_OR_RETURN(segment.binding,
                            ComputeSkinBinding(segment.base_mesh.mesh, segment.graph.vertex_node,
                                               segment.tracks.node_count, SegmentSkinOptions(segment)));
      segment.skin_parameters.reset();
    }
    if (!segment.patches.empty()) {
      AMRG_ASSIGN_OR_RETURN(EncodedPatches coded,
                            EncodeSmallerFramePatches(segment.patches, ShapeOfPatchedSegment(segment, 0)));
      for (size_t i = 0; i < segment.patches.size(); ++i)
        rep.frame_quality[segment.first_frame + segment.patches[i].frame].patch_bytes = coded.patch_bytes[i];
      rep.patched_frames += segment.patches.size();
    }
    rep.nodes += segment.tracks.node_count;
    rep.node_frames += static_cast<size_t>(segment.tracks.node_count) * segment.frame_count;
    rep.segments += 1;
    return sink(seq, std::move(segment));
  };
  std::optional<Tracker> tracker;
  std::vector<BaseFrame> tracked_bases;
  AnalysedFrames analysed(options.analysed_vertex_budget);  // the tracker's frames, for its measures and restarts
  std::optional<ConsistentSegment> consistent;
  std::optional<std::pair<int, Frame>> pending;
  std::vector<Material> sequence_materials;  // the first frame's, when it has several

  // A tracked segment leaves packed, corrected and measured. Its measure
  // stops at the first frame after its base that misses the bound
  // (FramesMissingTheBound); the segment ends before it, and the frames from
  // it to the segment's end are tracked afresh as one range (track_afresh)
  // with the miss as its base: the old pose layer's later misses say nothing
  // of where the new one's will be. `depth` counts the restarts in a row
  // whose segment kept its base alone; kMaxRestartDepth of them (or
  // kMaxRestartNesting restarts of one range, `nesting`) make every frame
  // from the miss on a segment alone (its base mesh is the frame itself).
  // A frame is re-analysed only where `analysed` no longer holds it.
  std::function<Status(int, int, int, int)> track_afresh;
  double restart_analysis_seconds = 0;  // of track_afresh's time, what is counted as read, clean, mu, graph, track
  // A segment of one frame: still (PackStillSegment), packed and finished.
  // Below the coarse bounds, quantised to the bound where that is proven
  // (PackBoundedKeyframe: no corrections, no measure), else corrected and
  // measured like any tracked segment. At coarse bounds the corrected
  // keyframe gives the lower RMS for its bytes (a coarse grid whose
  // vertices move along their normals onto the surface: samba_tvm E 1,
  // 8.72 bpvf at surface RMS 0.070 % against 8.63 at 0.092 % quantised);
  // at fine ones the two lie on one curve (E 0.1 quantised: 13.71 bpvf at
  // 0.0172 %; corrected, E 0.2: 13.82 at 0.0173 %), and the quantised one
  // costs a fifth of the time and holds the bound by construction.
  // A corrected keyframe that misses the bound (a coarse grid's chords
  // across a fold: `amrg-synth --remesh --pieces --seed 3` at E 0.3 had one
  // at 0.33 %) has no segment to restart in: the quantised one replaces it
  // where it is proven.
  auto finish_still = [&](int frame_index, const Frame& frame) -> StatusOr<EncodedSegment> {
    const auto t0 = std::chrono::steady_clock::now();
    FrameQuality& q = rep.frame_quality[static_cast<size_t>(frame_index)];
    q.correction_bytes = 0;  // what an earlier segment's pass over this frame left is not counted
    auto bounded_keyframe = [&]() -> StatusOr<std::optional<EncodedSegment>> {
      AMRG_ASSIGN_OR_RETURN(std::optional<BoundedKeyframe> bounded, PackBoundedKeyframe(frame_index, frame, options));
      if (!bounded) return std::optional<EncodedSegment>();
      rep.bytes_corrections -= q.correction_bytes;  // those of a corrected keyframe it replaces, if any
      q = FrameQuality();
      q.max_error_pct = 100.0 * bounded->vertex_distance / BoundingBoxDiagonal(frame.positions);
      q.keyframe = true;
      rep.t_measure += Seconds(t0);
      return std::optional<EncodedSegment>(std::move(bounded->segment));
    };
    if (!options.pose_only && !CoarseBound(options)) {
      AMRG_ASSIGN_OR_RETURN(std::optional<EncodedSegment> bounded, bounded_keyframe());
      if (bounded) return std::move(*bounded);
    }
    AMRG_ASSIGN_OR_RETURN(EncodedBaseMesh base_mesh, EncodeTrackedBaseMesh(frame, options));
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackStillSegment(frame_index, frame, std::move(base_mesh), options));
    AMRG_RETURN_IF_ERROR(FinishTrackedSegment(seg, files, analysed, options, 0, 0, rep).status());
    if (!options.pose_only && CoarseBound(options) && MissesTheBound(q, options)) {
      AMRG_ASSIGN_OR_RETURN(std::optional<EncodedSegment> bounded, bounded_keyframe());
      if (bounded) return std::move(*bounded);
    }
    rep.t_measure += Seconds(t0);
    return seg;
  };
  // FinishTrackedSegment on the base mesh itself and, where the segment's
  // second frame misses the bound there by less than kSubdivisionReach,
  // subdivided once more (up to options.subdivision_levels): a miss at once
  // is mostly the chords between the corrected vertices, which a level
  // halves at best (measured: 0.24 → 0.12–0.17 % on the generated figure),
  // and a pose layer that drifts later is not. `levels`: those of the last
  // try, which `seg` holds.
  auto finish_subdividing = [&](EncodedSegment& seg, uint32_t& levels, uint32_t stop_after_miss_by,
                                CorrectedPrefix* before_miss) -> StatusOr<uint32_t> {
    const EncodedSegment packed = seg;
    for (levels = 0;; ++levels) {
      AMRG_ASSIGN_OR_RETURN(const uint32_t measured, FinishTrackedSegment(seg, files, analysed, options, levels,
                                                                          stop_after_miss_by, rep, before_miss));
      // (Where the pass patched the second frame, it measured on.)
      if (measured != 2 || !WorthSubdividingFurther(rep.frame_quality[seg.first_frame + 1], levels, options))
        return measured;
      seg = packed;
    }
  };
  auto pack_tracked = [&](TrackSegment& track, const BaseFrame& base, int depth, int nesting) -> Status {
    if (track.frame_count() == 1) {
      AMRG_ASSIGN_OR_RETURN(EncodedSegment still, finish_still(track.first_frame, base.frame));
      return emit(std::move(still));
    }
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackTrackedSegment(track, base, options));
    const size_t correction_bytes_before = rep.bytes_corrections;
    auto t1 = std::chrono::steady_clock::now();
    uint32_t levels = 0;
    CorrectedPrefix before_miss;  // what the truncated segment below can keep
    AMRG_ASSIGN_OR_RETURN(const uint32_t measured,
                          finish_subdividing(seg, levels, std::numeric_limits<uint32_t>::max(), &before_miss));
    rep.t_measure += Seconds(t1);
    const std::vector<int> misses =
        FramesMissingTheBound(track, track.first_frame + static_cast<int>(measured) - 1, rep, options);
    const int tracked_last = track.last_frame;
    if (!misses.empty()) {
      // The frames before the first miss keep this segment, measured again
      // as what it now is (the same values: the corrections look back only).
      TruncateTrack(misses.front() - 1, &track);
      rep.bytes_corrections = correction_bytes_before;
      if (track.frame_count() == 1) {
        AMRG_ASSIGN_OR_RETURN(seg, finish_still(track.first_frame, base.frame));
      } else {
        AMRG_ASSIGN_OR_RETURN(seg, PackTrackedSegment(track, base, options));
        t1 = std::chrono::steady_clock::now();
        AMRG_RETURN_IF_ERROR(
            FinishTrackedSegment(seg, files, analysed, options, levels, 0, rep, nullptr, &before_miss).status());
        rep.t_measure += Seconds(t1);
      }
    }
    rep.predicted_node_frames += track.predicted_node_frames();
    const bool kept_base_alone = track.frame_count() == 1;
    AMRG_RETURN_IF_ERROR(emit(std::move(seg)));
    if (misses.empty()) return Status::Ok();
    const int next_depth = kept_base_alone ? depth + 1 : 0;
    if (next_depth >= kMaxRestartDepth || nesting + 1 >= kMaxRestartNesting) {
      rep.bound_restarts += static_cast<size_t>(tracked_last - misses.front() + 1);
      for (int f = misses.front(); f <= tracked_last; ++f)
        AMRG_RETURN_IF_ERROR(track_afresh(f, f, next_depth, nesting + 1));
      return Status::Ok();
    }
    rep.bound_restarts += 1;
    return track_afresh(misses.front(), tracked_last, next_depth, nesting + 1);
  };
  // A frame alone needs no analysis: it is a still segment.
  auto pack_still = [&](int frame_index) -> Status {
    if (const AnalysedFrames::Entry* kept = analysed.Find(frame_index)) {
      AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, finish_still(frame_index, kept->frame));
      return emit(std::move(seg));
    }
    auto t0 = std::chrono::steady_clock::now();
    AMRG_ASSIGN_OR_RETURN(Frame frame, ReadFrame(files[frame_index]));
    rep.t_read += Seconds(t0);
    std::vector<std::string> warnings;  // given when the frame was first read
    MapFrameMaterials(sequence_materials, &frame, &warnings);
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, finish_still(frame_index, frame));
    return emit(std::move(seg));
  };
  track_afresh = [&](int from, int to, int depth, int nesting) -> Status {
    if (from == to) return pack_still(from);
    Tracker afresh(options.tracker);
    std::vector<BaseFrame> bases;
    EncodeReport scratch;  // the frames' repairs and warnings were counted when they were first read
    const auto analysis_start = std::chrono::steady_clock::now();
    for (int i = from; i <= to; ++i) {
      const AnalysedFrames::Entry* kept = analysed.Find(i);
      std::optional<AnalysedFrames::Entry> again;  // read and analysed again
      if (kept == nullptr) {
        auto t0 = std::chrono::steady_clock::now();
        AMRG_ASSIGN_OR_RETURN(Frame frame, ReadFrame(files[i]));
        rep.t_read += Seconds(t0);
        MapFrameMaterials(sequence_materials, &frame, &scratch.warnings);
        AMRG_ASSIGN_OR_RETURN(Analysis a, Analyse(frame, files[i], options, scratch));
        again.emplace(AnalysedFrames::Entry{std::move(frame), std::move(a)});
      }
      const AnalysedFrames::Entry& entry = kept != nullptr ? *kept : *again;
      const Analysis& a = entry.analysis;
      auto t0 = std::chrono::steady_clock::now();
      AMRG_RETURN_IF_ERROR(afresh.Push(i, a.mesh, a.mu, a.graph));
      rep.t_track += Seconds(t0);
      if (afresh.current().first_frame == i)
        bases.push_back({entry.frame, a.mesh.frame_to_welded, VertexNodesWithHosts(a.mesh, a.graph)});
    }
    rep.t_clean += scratch.t_clean;
    rep.analysed_frames += scratch.analysed_frames;
    rep.t_mu += scratch.t_mu;
    rep.t_graph += scratch.t_graph;
    restart_analysis_seconds += Seconds(analysis_start);
    std::vector<TrackSegment> tracks = afresh.Finish();
    if (tracks.size() != bases.size())
      return Internal("encoder: " + std::to_string(tracks.size()) + " segments tracked again but " +
                      std::to_string(bases.size()) + " base frames kept");
    for (size_t s = 0; s < tracks.size(); ++s) AMRG_RETURN_IF_ERROR(pack_tracked(tracks[s], bases[s], depth, nesting));
    return Status::Ok();
  };
  // Set by the probes (track_frame): every tracked frame a keyframe, up to
  // where the tracker's range would have ended.
  bool keyframes_only = false;
  auto close_tracker = [&]() -> Status {
    keyframes_only = false;
    if (!tracker) return Status::Ok();
    auto t0 = std::chrono::steady_clock::now();
    const double analysed_before = restart_analysis_seconds;
    std::vector<TrackSegment> tracks = tracker->Finish();
    if (tracks.size() != tracked_bases.size())
      return Internal("encoder: " + std::to_string(tracks.size()) + " segments tracked but " +
                      std::to_string(tracked_bases.size()) + " base frames kept");
    for (size_t s = 0; s < tracks.size(); ++s) AMRG_RETURN_IF_ERROR(pack_tracked(tracks[s], tracked_bases[s], 0, 0));
    tracker.reset();
    tracked_bases.clear();
    analysed.Clear();
    rep.t_pack += Seconds(t0) - (restart_analysis_seconds - analysed_before);
    return Status::Ok();
  };
  auto close_consistent = [&]() -> Status {
    if (!consistent) return Status::Ok();
    auto t0 = std::chrono::steady_clock::now();
    rep.consistent_segments += 1;
    rep.consistent_frames += consistent->frame_count();
    rep.consistent_vertex_frames += consistent->frame_count() * consistent->base().positions.size();
    std::vector<size_t> correction_bytes;
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, consistent->Pack(&correction_bytes));
    for (size_t t = 0; t < correction_bytes.size(); ++t) {
      FrameQuality& q = rep.frame_quality[seg.first_frame + t];
      q.max_error_pct = consistent->max_error_pct()[t];
      q.correction_bytes = correction_bytes[t];
      rep.bytes_corrections += correction_bytes[t];
    }
    AMRG_RETURN_IF_ERROR(emit(std::move(seg)));
    consistent.reset();
    rep.t_pack += Seconds(t0);
    return Status::Ok();
  };
  double tracked_base_area = 0;  // surface area of the current tracked segment's base frame
  // The probe: where the tracker holds one segment and it reaches its
  // second frame, that segment is packed and its second frame measured at
  // once (PackTrackedSegment, FinishTrackedSegment stopping at the miss).
  // Where it misses, the packing would cut the segment to its base and track
  // afresh from the miss (pack_tracked), so that is done now: the base is a
  // keyframe and the tracker starts again from the frame that missed. After
  // kMaxRestartDepth such misses in a row, as on the last restart level,
  // every frame is a keyframe up to where the tracker's range would have
  // ended (close_tracker: a --segment-every boundary, a consistent run, the
  // end), and those frames are not analysed at all (no μ, no graph). The
  // bytes are those of packing the whole range first (on the sequences of
  // docs/RECONSTRUCTION.md); the analysis of most keyframes is spared.
  const bool probing = !options.pose_only && options.restart_where_bound_missed;
  int probe_misses = 0;  // in a row
  auto emit_keyframe = [&](int index, const Frame& frame) -> Status {
    AMRG_ASSIGN_OR_RETURN(EncodedSegment still, finish_still(index, frame));
    return emit(std::move(still));
  };
  auto track_frame = [&](int index, Frame frame) -> Status {
    if (keyframes_only) {
      rep.bound_restarts += 1;
      return emit_keyframe(index, frame);
    }
    AMRG_ASSIGN_OR_RETURN(Analysis a, Analyse(frame, files[index], options, rep));
    const double area = SurfaceArea(frame.positions, frame.triangles);
    if (tracker && std::fabs(area - tracked_base_area) > kShapeCutAreaShare * tracked_base_area) {
      rep.shape_cuts += 1;  // another shape: the pose layer of this segment cannot reach it
      AMRG_RETURN_IF_ERROR(close_tracker());
    }
    if (!tracker) tracker.emplace(options.tracker);
    analysed.Keep(index, frame, a);
    auto t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(tracker->Push(index, a.mesh, a.mu, a.graph));
    rep.t_track += Seconds(t0);
    if (tracker->current().first_frame == index) {  // the base frame of a new segment
      tracked_base_area = area;
      tracked_bases.push_back({std::move(frame), a.mesh.frame_to_welded, VertexNodesWithHosts(a.mesh, a.graph)});
      return Status::Ok();
    }
    if (!probing || tracked_bases.size() != 1 || tracker->current().first_frame != index - 1) return Status::Ok();
    t0 = std::chrono::steady_clock::now();
    AMRG_ASSIGN_OR_RETURN(EncodedSegment probe, PackTrackedSegment(tracker->current(), tracked_bases.back(), options));
    uint32_t levels = 0;
    AMRG_RETURN_IF_ERROR(finish_subdividing(probe, levels, 1, nullptr).status());
    rep.t_measure += Seconds(t0);
    if (!MissesTheBound(rep.frame_quality[static_cast<size_t>(index)], options)) {
      probe_misses = 0;
      return Status::Ok();
    }
    rep.bound_restarts += 1;
    const BaseFrame base = std::move(tracked_bases.back());
    tracker.reset();
    tracked_bases.clear();
    AMRG_RETURN_IF_ERROR(emit_keyframe(index - 1, base.frame));
    if (++probe_misses >= kMaxRestartDepth) {
      probe_misses = 0;
      keyframes_only = true;
      analysed.Clear();
      return emit_keyframe(index, frame);
    }
    // Tracked afresh from the frame that missed: it is the new base.
    tracker.emplace(options.tracker);
    t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(tracker->Push(index, a.mesh, a.mu, a.graph));
    rep.t_track += Seconds(t0);
    tracked_base_area = area;
    tracked_bases.push_back({std::move(frame), a.mesh.frame_to_welded, VertexNodesWithHosts(a.mesh, a.graph)});
    return Status::Ok();
  };
  auto start_consistent = [&](int index, const Frame& frame) -> Status {
    AMRG_ASSIGN_OR_RETURN(Analysis a, Analyse(frame, files[index], options, rep));
    auto t0 = std::chrono::steady_clock::now();
    AMRG_ASSIGN_OR_RETURN(ConsistentSegment c, ConsistentSegment::Start(index, frame, a.mesh, a.graph, options));
    consistent.emplace(std::move(c));
    rep.t_track += Seconds(t0);
    return Status::Ok();
  };

  auto add_consistent = [&](int index, const Frame& frame) -> Status {
    // Not cleaned (nothing else needs it): the fit skips non-finite vertices, counted here.
    for (const Vec3& p : frame.positions)
      if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z())) ++rep.nonfinite_vertices;
    auto t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(consistent->Add(index, frame));
    rep.t_track += Seconds(t0);
    return Status::Ok();
  };

  // Two cores on a stream: frame i+1 is read and parsed on a second thread
  // while frame i is analysed and tracked (reading is a third of a consistent
  // encode). The frames, and the order of everything done with them, are
  // those of a sequential read, so the bytes are the same for any thread
  // count; errors surface in frame order too. mu.threads = 1: one thread.
  struct FrameRead {
    StatusOr<Frame> frame;
    ReadReport report;
    double seconds;
  };
  auto read_frame = [&files](size_t i) {
    const auto t0 = std::chrono::steady_clock::now();
    ReadReport read_report;
    StatusOr<Frame> frame = ReadFrame(files[i], &read_report);
    return FrameRead{std::move(frame), std::move(read_report), Seconds(t0)};
  };
  // The texture and the materials are the directory's first frame's, for a
  // chunk too: every chunk of a sequence then carries the same ones.
  // The UV bits follow the texture (EncoderOptions::uv_bits), set here
  // before any base mesh is coded.
  auto store_sequence_parts = [&](const Frame& first_frame) -> Status {
    int largest_side = 0;
    if (first_frame.materials.size() > 1) {
      AMRG_RETURN_IF_ERROR(StoreMaterials(first_frame, options, rep, &seq, largest_side));
      sequence_materials = first_frame.materials;
    } else if (!first_frame.texture_path.empty()) {
      AMRG_ASSIGN_OR_RETURN(EncodedTexture tex, StoreTexture(first_frame.texture_path, options, rep, largest_side));
      seq.texture = std::move(tex);
    }
    options.base_mesh.uv_bits = UvBits(first_frame, largest_side, requested);
    rep.uv_bits = first_frame.has_uvs() ? options.base_mesh.uv_bits : 0;
    return Status::Ok();
  };
  if (first > 0) {
    AMRG_ASSIGN_OR_RETURN(Frame first_frame, ReadFrame(all_files[0]));
    AMRG_RETURN_IF_ERROR(store_sequence_parts(first_frame));
  }
  // --segment-every: a frame whose index in the directory is a multiple of
  // segment_every starts a segment, with nothing carried over from the frames
  // before it (the pending frame is tracked, the tracker closed), so that the
  // segments are those of a chunk that starts there.
  auto starts_segment = [&](size_t i) {
    return options.segment_every > 0 && i > 0 && (first + i) % options.segment_every == 0;
  };

  const bool read_ahead = options.mu.threads != 1;
  std::future<FrameRead> next_read;
  if (read_ahead && !files.empty()) next_read = std::async(std::launch::async, read_frame, size_t{0});
  for (size_t i = 0; i < files.size(); ++i) {
    const int index = static_cast<int>(i);
    FrameRead current = read_ahead ? next_read.get() : read_frame(i);
    if (read_ahead && i + 1 < files.size()) next_read = std::async(std::launch::async, read_frame, i + 1);
    StatusOr<Frame>& frame = current.frame;
    const ReadReport& read = current.report;
    if (!frame.ok()) return frame.status();
    rep.t_read += current.seconds;  // on the second thread when reading ahead
    rep.input_bytes += read.input_bytes;
    rep.duplicated_vertices += read.duplicated_vertices;
    rep.canonical_bytes += 12 * frame->positions.size() + 12 * frame->triangles.size() + 8 * frame->uvs.size();
    seq.frame_names.push_back(FrameStem(files[i]));
    for (const std::string& w : read.warnings)
      if (std::find(rep.warnings.begin(), rep.warnings.end(), w) == rep.warnings.end()) rep.warnings.push_back(w);
    if (i == 0 && first == 0) AMRG_RETURN_IF_ERROR(store_sequence_parts(*frame));
    MapFrameMaterials(sequence_materials, &*frame, &rep.warnings);

    if (starts_segment(i)) {
      AMRG_RETURN_IF_ERROR(close_consistent());
      if (pending) AMRG_RETURN_IF_ERROR(track_frame(pending->first, std::move(pending->second)));
      pending.reset();
      AMRG_RETURN_IF_ERROR(close_tracker());
    }
    if (consistent && SameConnectivity(consistent->base(), *frame) && consistent->HasRoomForAFrame()) {
      AMRG_RETURN_IF_ERROR(add_consistent(index, *frame));
    } else {
      AMRG_RETURN_IF_ERROR(close_consistent());
      if (pending && SameConnectivity(pending->second, *frame)) {
        AMRG_RETURN_IF_ERROR(close_tracker());
        AMRG_RETURN_IF_ERROR(start_consistent(pending->first, pending->second));
        pending.reset();
        AMRG_RETURN_IF_ERROR(add_consistent(index, *frame));
      } else {
        if (pending) AMRG_RETURN_IF_ERROR(track_frame(pending->first, std::move(pending->second)));
        pending.emplace(index, std::move(frame).value());
      }
    }
    if (options.progress) options.progress(i + 1, files.size());
  }
  if (pending) AMRG_RETURN_IF_ERROR(track_frame(pending->first, std::move(pending->second)));
  AMRG_RETURN_IF_ERROR(close_consistent());
  AMRG_RETURN_IF_ERROR(close_tracker());
  // Tracked frames of a pose-only encode go unmeasured where
  // tracked_error_samples is 0: said, not left silent. (With corrections
  // the bound is proven whatever the samples; before 2026-12-22 it was
  // sampled, and 0 samples held samba_tvm at E 0.5 to no bound: 59 of 60
  // frames beyond it, the worst at 8.2 %, with no word.)
  const size_t unmeasured = static_cast<size_t>(std::count_if(
      rep.frame_quality.begin(), rep.frame_quality.end(), [](const FrameQuality& q) { return q.max_error_pct < 0; }));
  if (unmeasured > 0) {
    std::ostringstream w;
    w << unmeasured << " of " << files.size() << " frames were not measured (measure samples 0)";
    rep.warnings.push_back(w.str());
  }

  seq.source_bytes = rep.input_bytes;
  rep.frames = files.size();
  return seq;
}

StatusOr<EncodedSequence> EncodeFrames(const std::string& frames_dir, const EncoderOptions& options,
                                       EncodeReport* report) {
  std::vector<EncodedSegment> segments;
  AMRG_ASSIGN_OR_RETURN(EncodedSequence seq,
                        EncodeFramesToSink(
                            frames_dir, options,
                            [&segments](const EncodedSequence&, EncodedSegment&& segment) {
                              segments.push_back(std::move(segment));
                              return Status::Ok();
                            },
                            report));
  seq.segments = std::move(segments);
  return seq;
}

namespace {

// The report's byte counts: payloads by part (as MeasureParts counts them),
// from the segments' chunks as written and the header's textures.
class PartCounter {
 public:
  void Segment(std::string_view chunks) {
    for (size_t pos = 0; pos + 8 <= chunks.size();) {
      const std::string_view type = chunks.substr(pos, 4);
      uint32_t length = 0;
      for (int i = 0; i < 4; ++i) length |= uint32_t{static_cast<uint8_t>(chunks[pos + 4 + i])} << (8 * i);
      if (type == "BMSH" || type == "CUVS" || type == "FMAT") base_mesh_ += length;
      else if (type == "SKIN") binding_ += length;
      else if (type == "TRCK") tracks_ += length;
      else if (type == "GRPH") graph_ += length;
      else if (IsCorrectionsChunk(type)) corrections_ += length;
      else if (type == "PTCH" || type == "PTCA") patches_ += length;
      pos += 12 + uint64_t{length};
    }
  }
  void Report(const EncodedSequence& header, uint64_t total, EncodeReport* report) const {
    report->bytes_total = total;
    report->bytes_texture = header.texture ? header.texture->bytes.size() : 0;  // the image files
    for (const EncodedTexture& t : header.extra_textures) report->bytes_texture += t.bytes.size();
    report->bytes_base_mesh = base_mesh_;
    report->bytes_binding = binding_;
    report->bytes_tracks = tracks_;
    report->bytes_graph = graph_;
    report->bytes_corrections = corrections_;
    report->bytes_patches = patches_;
  }

 private:
  size_t base_mesh_ = 0, binding_ = 0, tracks_ = 0, graph_ = 0, corrections_ = 0, patches_ = 0;
};

}  // namespace

// Each segment is written into its chunks when it is closed and dropped:
// an encode holds one segment and the compressed bytes.
StatusOr<std::string> EncodeToBytes(const std::string& frames_dir, const EncoderOptions& options,
                                    EncodeReport* report) {
  std::string chunks;
  uint32_t segments = 0;
  uint64_t next_frame = 0;
  PartCounter parts;
  auto write_segment = [&](const EncodedSequence& header, EncodedSegment&& segment) -> Status {
    AMRG_ASSIGN_OR_RETURN(std::string bytes,
                          WriteSegmentChunks(segment, segments, next_frame, !header.materials.empty()));
    parts.Segment(bytes);
    chunks += bytes;
    segments += 1;
    next_frame += segment.frame_count;
    return Status::Ok();
  };
  AMRG_ASSIGN_OR_RETURN(EncodedSequence header, EncodeFramesToSink(frames_dir, options, write_segment, report));
  AMRG_ASSIGN_OR_RETURN(std::string bytes, WriteContainerWithSegmentChunks(header, segments, chunks));
  if (report) parts.Report(header, bytes.size(), report);
  return bytes;
}

// The same bytes, with the segments spilled to disk as they are made: what
// grows with the sequence's length is its frame names and the per-frame
// report, not the segments or the file.
Status EncodeToFile(const std::string& frames_dir, const std::string& path, const EncoderOptions& options,
                    EncodeReport* report) {
  AMRG_ASSIGN_OR_RETURN(std::unique_ptr<ContainerFileWriter> writer, ContainerFileWriter::Create(path));
  PartCounter parts;
  auto write_segment = [&](const EncodedSequence& header, EncodedSegment&& segment) -> Status {
    AMRG_ASSIGN_OR_RETURN(std::string bytes, writer->Add(segment, !header.materials.empty()));
    parts.Segment(bytes);
    return Status::Ok();
  };
  AMRG_ASSIGN_OR_RETURN(EncodedSequence header, EncodeFramesToSink(frames_dir, options, write_segment, report));
  AMRG_ASSIGN_OR_RETURN(uint64_t size, writer->Finish(header));
  if (report) parts.Report(header, size, report);
  return Status::Ok();
}

StatusOr<PartSizes> MeasureParts(const EncodedSequence& sequence) {
  PartSizes p;
  if (sequence.texture) p.texture = sequence.texture->bytes.size();
  for (const EncodedTexture& t : sequence.extra_textures) p.texture += t.bytes.size();
  for (const EncodedSegment& s : sequence.segments) {
    // CUVS is the base mesh's UVs, FMAT its triangles' materials
    p.base_mesh += s.base_mesh.bytes.size() + s.base_mesh.corner_uvs.size() + s.base_mesh.face_materials.size();
    AMRG_ASSIGN_OR_RETURN(std::string tracks, EncodeTracks(s.tracks));
    AMRG_ASSIGN_OR_RETURN(std::string graph, EncodeGraph(s.graph));
    p.tracks += tracks.size();
    p.graph += graph.size();
    if (s.corrections) {
      AMRG_ASSIGN_OR_RETURN(std::string corrections, EncodeSegmentCorrections(s));
      p.corrections += corrections.size();
    }
    if (!s.patches.empty()) {
      AMRG_ASSIGN_OR_RETURN(EncodedPatches patches, EncodeSmallerFramePatches(s.patches, ShapeOfPatchedSegment(s, 0)));
      p.patches += patches.payload.size();
    }
    if (!s.binding.vertices.empty()) {
      AMRG_ASSIGN_OR_RETURN(std::string skin, EncodeSkinBinding(s.binding, s.tracks.node_count));
      p.binding += skin.size();
    }
  }
  p.total = p.base_mesh + p.texture + p.binding + p.tracks + p.graph + p.corrections + p.patches;
  return p;
}

}  // namespace amrg

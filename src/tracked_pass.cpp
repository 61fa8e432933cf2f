// A tracked segment's second pass: see tracked_pass.h.
#include "tracked_pass.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "amrg/frame_patch.h"
#include "amrg/io.h"
#include "amrg/metrics.h"
#include "amrg/proven_distance.h"
#include "amrg/subdivision.h"
#include "amrg/surface_corrections.h"
#include "amrg/surface_distance.h"

namespace amrg::internal {

StatusOr<Analysis> Analyse(const Frame& frame, const std::string& name, const EncoderOptions& options,
                           EncodeReport& rep) {
  Analysis a;
  rep.analysed_frames += 1;
  auto t0 = std::chrono::steady_clock::now();
  auto mesh = CleanFrame(frame);
  if (!mesh.ok()) return Status(mesh.status().code(), name + ": " + mesh.status().message());
  rep.t_clean += Seconds(t0);
  rep.degenerate_faces += mesh->report.degenerate_faces;
  rep.nonfinite_vertices += mesh->report.nonfinite_vertices;
  rep.tiny_components += mesh->report.tiny_components;
  a.mesh = std::move(mesh).value();

  t0 = std::chrono::steady_clock::now();
  auto mu = ComputeMu(a.mesh, options.mu);
  if (!mu.ok()) return Status(mu.status().code(), name + ": " + mu.status().message());
  rep.t_mu += Seconds(t0);
  a.mu = std::move(mu).value();
  t0 = std::chrono::steady_clock::now();
  auto graph = BuildReebGraph(a.mesh, a.mu, options.reeb);
  if (!graph.ok()) return Status(graph.status().code(), name + ": " + graph.status().message());
  rep.t_graph += Seconds(t0);
  a.graph = std::move(graph).value();
  return a;
}

namespace {
// Whether the encoder acts on frames that miss the bound at all.
bool ActsOnMisses(const EncoderOptions& options) { return !options.pose_only && options.restart_where_bound_missed; }
}  // namespace

bool MissesTheBound(const FrameQuality& q, const EncoderOptions& options) {
  return ActsOnMisses(options) && q.proven && !q.within_bound;
}

bool WorthSubdividingFurther(const FrameQuality& second, uint32_t levels, const EncoderOptions& options) {
  return ActsOnMisses(options) && second.proven && !second.unpatched_within_bound &&
         second.unpatched_error_pct <= kSubdivisionReach * options.max_error_pct &&
         levels < std::min(options.subdivision_levels, kMaxSubdivisionLevels);
}

std::vector<int> FramesMissingTheBound(const TrackSegment& track, int last_measured, const EncodeReport& rep,
                                       const EncoderOptions& options) {
  std::vector<int> misses;
  for (int t = track.first_frame + 1; t <= std::min(track.last_frame, last_measured); ++t)
    if (MissesTheBound(rep.frame_quality[static_cast<size_t>(t)], options)) misses.push_back(t);
  return misses;
}

void TruncateTrack(int last_frame, TrackSegment* track) {
  track->last_frame = last_frame;
  for (NodeTrack& node : track->nodes) node.poses.resize(static_cast<size_t>(track->frame_count()));
}

namespace {

struct PatchedFrame {
  FramePatch patch;
  double largest_measured = 0;  // absolute
};

// The local patch of a decoded frame that misses the bound (`bound`,
// absolute; `decoded_proof`, `input_proof`: the frame's own proof, both directions):
// searched at the distances kPatchDistanceShares of it, nearest last, and
// kept at the first whose patched frame is proven within the bound. None
// where the patch would take more than `max_bytes` or no distance gets there.
StatusOr<std::optional<PatchedFrame>> PatchMissedFrame(const Frame& original, const SurfaceDistance& surface,
                                                       const Frame& decoded, const ProvenTriangles& decoded_proof,
                                                       const ProvenTriangles& input_proof,
                                                       uint32_t t, double bound, size_t max_bytes,
                                                       const EncoderOptions& options) {
  PatchOptions search;
  search.quantisation = kPatchQuantisationShare * bound;
  search.base_mesh = options.base_mesh;
  for (const double share : kPatchDistanceShares) {
    search.distance = share * bound;
    // The frame's proofs are at the bound.
    search.decoded_proof = share == 1.0 ? &decoded_proof : nullptr;
    search.input_proof = share == 1.0 ? &input_proof : nullptr;
    AMRG_ASSIGN_OR_RETURN(std::optional<BuiltPatch> built, BuildFramePatch(original, surface, decoded, t, search));
    if (!built || FramePatchBytes(built->patch) > max_bytes) break;  // a nearer distance only adds to it
    if (built->proven) return std::optional<PatchedFrame>(PatchedFrame{std::move(built->patch), built->largest_measured});
    // Draco changed the added triangles: the patched frame is proven afresh.
    Frame patched = decoded;
    AMRG_RETURN_IF_ERROR(ApplyFramePatch(built->patch, patched));
    AMRG_ASSIGN_OR_RETURN(ProvenFrameDistance distance, ProveFrameDistance(original, surface, patched, bound));
    if (distance.within)
      return std::optional<PatchedFrame>(PatchedFrame{std::move(built->patch), distance.largest_measured});
  }
  return std::optional<PatchedFrame>();
}

}  // namespace

StatusOr<uint32_t> FinishTrackedSegment(EncodedSegment& packed, const std::vector<std::string>& files,
                                        const AnalysedFrames& analysed, const EncoderOptions& options,
                                        uint32_t subdivision_levels, uint32_t stop_after_miss_by, EncodeReport& rep,
                                        CorrectedPrefix* before_miss,
                                        const CorrectedPrefix* reuse) {
  size_t V = packed.base_mesh.mesh.positions.size();
  const bool fits = V * packed.frame_count <= ContainerLimits::kMaxCorrectionVertexFrames;
  if (!options.pose_only && !fits)
    rep.warnings.push_back("the remeshed segment at frame " + std::to_string(packed.first_frame) + " (" +
                           std::to_string(packed.frame_count) + " frames x " + std::to_string(V) +
                           " base vertices) is too long for corrections (at most 2^25 vertex-frames): pose layer only");
  const bool correct = !options.pose_only && fits;
  const bool measured = !options.pose_only || options.tracked_error_samples > 0;
  if (!correct && !measured) return packed.frame_count;
  EncodedSegment seg = packed;
  if (seg.binding.vertices.empty()) {  // derived as the decoder derives it
    AMRG_ASSIGN_OR_RETURN(seg.binding, ComputeSkinBinding(seg.base_mesh.mesh, seg.graph.vertex_node,
                                                          seg.tracks.node_count, SegmentSkinOptions(seg)));
  }
  CorrectionFrames frames;
  CoincidentVertices coincident;
  VertexCorrections corrections;
  uint32_t levels = 0;
  if (correct) {
    // The corrections' mesh: the base mesh subdivided (subdivision.h) where
    // asked and the segment's vertex-frames allow.
    for (levels = std::min(subdivision_levels, kMaxSubdivisionLevels); levels > 0; --levels) {
      AMRG_ASSIGN_OR_RETURN(SubdividedBase fine, SubdivideBase(seg.base_mesh.mesh, seg.binding, levels));
      if (fine.mesh.positions.size() * seg.frame_count > ContainerLimits::kMaxCorrectionVertexFrames) continue;
      seg.subdivision_levels = levels;
      seg.subdivided_mesh = std::move(fine.mesh);
      seg.subdivided_binding = std::move(fine.binding);
      break;
    }
    V = seg.CorrectedMesh().positions.size();
    seg.welded_corrections = true;
    frames = ComputeCorrectionFrames(seg.CorrectedMesh(), seg.CorrectedBinding());
    coincident = FindCoincidentVertices(seg.CorrectedMesh(), frames);
    corrections.vertex_count = static_cast<uint32_t>(V);
  }
  // A pose-only encode samples its frames for the report; otherwise each
  // frame is proven within the bound or not (proven_distance.h).
  EvalOptions eval;
  eval.samples = options.tracked_error_samples;
  eval.threads = options.mu.threads;
  eval.vertices_in_hausdorff = true;
  Frame decoded = seg.CorrectedMesh();
  std::vector<uint64_t> decoded_hash;
  std::vector<FramePatch> patches;
  const bool patching = correct && options.local_patches && options.restart_where_bound_missed;
  // A patch costs at most this: a restart would cost a base mesh. The base
  // frame (t = 0) has no restart to fall back on, so its patch may cost up
  // to the base mesh itself.
  const size_t max_patch_bytes = static_cast<size_t>(kPatchShareOfBaseMesh * packed.base_mesh.bytes.size());
  const size_t max_base_frame_patch_bytes = packed.base_mesh.bytes.size();
  bool reused = false;
  if (correct && reuse != nullptr && reuse->levels == levels && reuse->corrections.vertex_count == V &&
      reuse->corrections.frame_count == seg.frame_count) {
    seg.corrections = reuse->corrections;
    reused = CheckClosedLoop(seg, frames, reuse->decoded_hash).ok();
    if (reused) corrections = reuse->corrections, patches = reuse->patches;
    seg.corrections.reset();
  }
  // What the corrections cannot remove (input the base mesh does not cover,
  // triangles across a fold): the previous frame's measured RMS, absolute.
  // Steps finer than it buy bits and no accuracy, so a frame's bound is at
  // least that (quantisation then adds about 2 % to the RMS in quadrature).
  double floor = 0;
  for (uint32_t t = 0; t < (reused ? 0 : seg.frame_count); ++t) {
    const AnalysedFrames::Entry* kept = analysed.Find(static_cast<int>(seg.first_frame + t));
    Frame read;
    if (kept == nullptr) {
      AMRG_ASSIGN_OR_RETURN(read, ReadFrame(files[seg.first_frame + t]));
    }
    const Frame& original = kept != nullptr ? kept->frame : read;
    const double diagonal = BoundingBoxDiagonal(original.positions);
    // One tree of the input's surface, for its corrections and its measure
    // (this loop runs only for one of them: see the return above).
    StatusOr<SurfaceDistance> surface = SurfaceDistance::Build(original.positions, original.triangles);
    if (!surface.ok())
      return Status(surface.status().code(), files[seg.first_frame + t] + ": " + surface.status().message());
    if (correct) {
      const double bound = std::max(options.max_error_pct / 100.0 * diagonal, floor);
      const CorrectionSteps steps = QuantisationSteps(bound, options, CorrectionKind::kSurface);
      SurfaceFitOptions fit;
      fit.max_offset = kSurfaceMaxOffsetShare * diagonal;
      fit.off_normal_distance = kOffNormalShareOfBound * bound;
      AMRG_ASSIGN_OR_RETURN(decoded.positions,
                            AppendSurfaceCorrectionFrame(seg, frames, coincident, t, *surface, steps,
                                                         PredictionSlack(options, CorrectionKind::kSurface), fit,
                                                         &corrections));
      decoded_hash.push_back(HashPositions(decoded.positions));
    } else {
      AMRG_RETURN_IF_ERROR(Reconstruct(seg, t, ReconstructMethod::kSkin, decoded.positions));
    }
    FrameQuality& q = rep.frame_quality[seg.first_frame + t];
    q.patch_bytes = 0;  // set when the segment is emitted
    if (!options.pose_only) {
      const double bound = options.max_error_pct / 100.0 * diagonal;
      AMRG_ASSIGN_OR_RETURN(ProvenFrameDistance distance, ProveFrameDistance(original, *surface, decoded, bound));
      q.max_error_pct = q.unpatched_error_pct = 100.0 * distance.largest_measured / diagonal;
      q.proven = true;
      q.within_bound = q.unpatched_within_bound = distance.within;
      // What the corrections leave, unpatched.
      floor = distance.vertex_rms;
      // Before a subdivision level more (finish_subdividing tries one where
      // the second frame misses unpatched): on samba_tvm at E 0.5 that
      // order took 177 008 B at surface RMS 0.0708 %, subdividing first
      // 199 499 B at 0.0696 %. The base frame itself can miss too, where its
      // base mesh's grid moved vertices along the surface past a border or
      // a crease that frame 0's normal corrections cannot bring back.
      if (patching && MissesTheBound(q, options)) {
        AMRG_ASSIGN_OR_RETURN(std::optional<PatchedFrame> patched,
                              PatchMissedFrame(original, *surface, decoded, distance.decoded, distance.input, t, bound,
                                               t == 0 ? max_base_frame_patch_bytes : max_patch_bytes, options));
        if (patched) {
          q.max_error_pct = 100.0 * patched->largest_measured / diagonal;
          q.within_bound = true;
          patches.push_back(std::move(patched->patch));
        }
      }
    } else if (measured) {
      AMRG_ASSIGN_OR_RETURN(FrameError error, CompareFrames(original, decoded, eval, &*surface));
      q.max_error_pct = q.unpatched_error_pct = error.hausdorff_pct;
      q.sampled = true;
    }
    if (t >= 1 && t <= stop_after_miss_by && MissesTheBound(rep.frame_quality[seg.first_frame + t], options)) {
      if (before_miss != nullptr && correct) {
        before_miss->levels = levels;
        before_miss->corrections = std::move(corrections);
        VertexCorrections& k = before_miss->corrections;
        k.frame_count = t;
        k.steps.resize(t);
        k.modes.resize(t);
        k.values.resize(size_t{t} * V);
        before_miss->decoded_hash.assign(decoded_hash.begin(), decoded_hash.begin() + t);
        before_miss->patches = std::move(patches);  // all of frames before t
      }
      return t + 1;
    }
  }
  // --store-binding: the binding derived above goes with the segment (not
  // derived once more when it is emitted).
  const bool store = options.store_binding && seg.graph.nodes.size() > 1 && packed.binding.vertices.empty();
  if (!correct) {
    if (store) packed.binding = seg.binding;
    return seg.frame_count;
  }
  std::vector<size_t> correction_bytes;
  seg.corrections = std::move(corrections);
  AMRG_RETURN_IF_ERROR(EncodeSegmentCorrections(seg, &correction_bytes).status());
  // The closed loop's proof, as for a consistent segment: the decoder's path
  // gives bit for bit what the corrections were quantised against.
  if (!reused) AMRG_RETURN_IF_ERROR(CheckClosedLoop(seg, frames, decoded_hash));
  for (size_t t = 0; t < correction_bytes.size(); ++t) {
    rep.frame_quality[seg.first_frame + t].correction_bytes = correction_bytes[t];
    rep.bytes_corrections += correction_bytes[t];
  }
  packed.corrections = std::move(seg.corrections);
  packed.subdivision_levels = seg.subdivision_levels;
  packed.welded_corrections = seg.welded_corrections;
  packed.patches = std::move(patches);
  if (store) packed.binding = std::move(seg.binding);
  return seg.frame_count;
}

}  // namespace amrg::internal

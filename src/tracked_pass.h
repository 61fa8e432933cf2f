// Stages 6c and 8 for remeshed (tracked) segments: each frame's analysis
// (clean, μ, Reeb graph) kept while the tracker may come back to it, and a
// tracked segment's second pass over its frames: the surface corrections
// quantised in closed loop, the encoder's measure of every decoded frame,
// and where a frame misses the bound, where the segment must end. Internal
// to the library (EncodeFramesToSink, encoder.cpp).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "segment_packing.h"

namespace amrg::internal {

// How far (share of the diagonal) a remeshed frame's surface correction may
// move a base vertex: the pose layer of a tracked segment is off by 0.3–0.8 %
// RMS, a few per cent at worst; a surface farther than this along the normal
// belongs to another part (the other leg).
constexpr double kSurfaceMaxOffsetShare = 0.03;
// A vertex whose normal line ends farther than this share of the frame's
// bound from the surface goes to its closest point (SurfaceFitOptions). On
// `amrg-synth --remesh --frames 30` at E = 1: 11 segments, 102 867 B with
// normal moves only; 1 segment, 24 369 B with them.
constexpr double kOffNormalShareOfBound = 0.25;

// One frame's analysis: clean, μ, Reeb graph (timed into the report).
struct Analysis {
  CleanMesh mesh;
  MuField mu;
  ReebGraph graph;
};

StatusOr<Analysis> Analyse(const Frame& frame, const std::string& name, const EncoderOptions& options,
                           EncodeReport& rep);

// The frames of the tracker's current range as read (materials mapped) and
// analysed, kept so that what comes back to them (the measure of each
// packed segment, the restarts that track a frame afresh) neither reads nor
// analyses them again: the analysis of a frame does not depend on the
// segment it is tracked in, so the results are the same. Up to
// EncoderOptions::analysed_vertex_budget vertices; frames beyond it are
// read and analysed again when needed.
class AnalysedFrames {
 public:
  explicit AnalysedFrames(size_t vertex_budget) : budget_(vertex_budget) {}
  struct Entry {
    Frame frame;
    Analysis analysis;
  };
  void Keep(int index, const Frame& frame, const Analysis& analysis) {
    if (vertices_ + frame.positions.size() > budget_ || entries_.count(index)) return;
    vertices_ += frame.positions.size();
    entries_.emplace(index, Entry{frame, analysis});
  }
  const Entry* Find(int index) const {
    const auto it = entries_.find(index);
    return it == entries_.end() ? nullptr : &it->second;
  }
  void Clear() { entries_.clear(), vertices_ = 0; }

 private:
  size_t budget_;
  std::map<int, Entry> entries_;
  size_t vertices_ = 0;
};

// Whether a measured frame misses the bound in a way the encoder acts on:
// not proven within it (proven_distance.h), corrections on, restarts kept.
// Until 2026-12-22 the measure sampled the surfaces and a frame missed above
// 0.8 of the bound (the samples' tolerance); the proof needs none.
bool MissesTheBound(const FrameQuality& q, const EncoderOptions& options);

// What a tracked segment's pass keeps of the frames before a miss (see
// FinishTrackedSegment), and gives a later pass over them to reuse.
struct CorrectedPrefix {
  uint32_t levels = 0;
  VertexCorrections corrections;
  std::vector<FramePatch> patches;
  std::vector<uint64_t> decoded_hash;
};

// A tracked segment's second pass over its input frames, read again from
// `files`: unless pose-only, the surface corrections (stage 6c) that move
// its base vertices onto each frame's surface, quantised in closed loop
// against the decoder's pose layer; then the surface distance (Hausdorff,
// both directions, % of the input frame's diagonal) of each decoded frame to
// its input, which the report must give (nothing bounds it for a remeshed
// frame). Where a frame t in 1..stop_after_miss_by (of the segment) misses
// the bound, the pass stops after it and leaves `packed` as it was (the
// caller packs a shorter segment), and `before_miss`, if given, gets the
// corrections of frames 0..t-1. Returns the frames measured.
//
// `reuse`: such corrections of an earlier pass whose segment this one cuts
// short at its miss. The corrections look back only, so they are this
// segment's where the decoder's pose layer of its frames is the same; the
// closed loop's check proves it (else every frame is done again), and the
// frames' measures stand.
StatusOr<uint32_t> FinishTrackedSegment(EncodedSegment& packed, const std::vector<std::string>& files,
                                        const AnalysedFrames& analysed, const EncoderOptions& options,
                                        uint32_t subdivision_levels, uint32_t stop_after_miss_by, EncodeReport& rep,
                                        CorrectedPrefix* before_miss = nullptr,
                                        const CorrectedPrefix* reuse = nullptr);

// A local patch (frame_patch.h) keeps a frame that misses the bound in its
// segment where it takes at most this share of the segment's base mesh
// bytes: a restart there would cost a base mesh and the start of a new pose
// layer, and the patches of the frames after it tend to grow as the pose
// layer drifts.
constexpr double kPatchShareOfBaseMesh = 0.25;
// The patch's distance (PatchOptions::distance), as shares of the bound E,
// tried in turn until the patched frame is proven within E; and its
// vertices' quantisation distance. The search proves the patched frame
// within the distance (and the quantisation), so the first mostly holds;
// the others are for a patch mesh Draco changed (a sliver dropped).
constexpr double kPatchDistanceShares[] = {1.0, 0.75, 0.5};
constexpr double kPatchQuantisationShare = 0.4;

// How segments restart where frames miss the bound (EncodeFramesToSink):
// after this many restarts in a row whose segment kept its base alone, every
// frame from the miss on is a segment alone; so it is too after
// kMaxRestartNesting restarts of one range (the restarts recurse).
constexpr int kMaxRestartDepth = 3;
constexpr int kMaxRestartNesting = 64;
// A tracked segment whose second frame misses the bound by less than this
// factor is tried on its base mesh subdivided once more (finish_subdividing).
constexpr double kSubdivisionReach = 2.0;

// Whether a tracked segment corrected at `levels` subdivision levels, whose
// second frame measured `second`, is tried at one level more: that frame
// missed the bound (before any patch) by less than kSubdivisionReach, and
// the options allow another level.
bool WorthSubdividingFurther(const FrameQuality& second, uint32_t levels, const EncoderOptions& options);

// The frames after a tracked segment's base, up to `last_measured`, that
// miss the bound (MissesTheBound).
std::vector<int> FramesMissingTheBound(const TrackSegment& track, int last_measured, const EncodeReport& rep,
                                       const EncoderOptions& options);

// The segment's first frames only, up to `last_frame`.
void TruncateTrack(int last_frame, TrackSegment* track);

}  // namespace amrg::internal

// Chunked encoding: a long sequence encoded as chunks of frames (on many
// machines), then joined into one file without re-encoding. See
// docs/CHUNKS.md.
//
// A chunk file is an ordinary .amrg file of frames A..B of a directory
// (EncoderOptions::first_frame / last_frame): its segments cover its own
// frames [0, B - A], so a decoder of the chunk alone outputs them as frames
// 0..B-A, under the directory's own frame names. Where the chunk starts is
// recorded in a sequence-level chunk the container does not interpret
// (kFirstFrameChunk, docs/FORMAT.md "Unknown chunks"): absent means 0. The
// format is unchanged: every 1.x reader keeps it as an unknown chunk.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "amrg/container.h"
#include "amrg/status.h"

namespace amrg {

// Type of the sequence-level chunk that says at which frame of the whole
// sequence a chunk file starts. Payload: first_frame VARUI, nothing else.
constexpr const char kFirstFrameChunk[] = "frst";

// The first frame `sequence` holds of the whole sequence: its
// kFirstFrameChunk's value, 0 without one. InvalidData for a malformed
// payload or two such chunks.
StatusOr<uint32_t> SequenceFirstFrame(const EncodedSequence& sequence);
// Records `first_frame` (replacing any earlier record; 0 removes it).
void SetSequenceFirstFrame(EncodedSequence* sequence, uint32_t first_frame);

struct JoinReport {
  uint32_t first_frame = 0, frame_count = 0;  // of the joined sequence
  size_t segments = 0;
};

// Joins files whose frames follow each other into one, without re-encoding:
// every segment's chunks are copied verbatim, but for its SEGM chunk (index
// and first frame renumbered); frame names are concatenated, source bytes
// summed; the result starts where the first part starts. Every part must
// agree with the first on everything but its frames (fps, textures,
// materials, frame names present or not, other sequence-level chunks:
// Equal() of the headers) and start at the frame where the parts before it
// end. Errors are one line naming the part and what disagrees, e.g.
//   "b.amrg starts at frame 40 but a.amrg ends at frame 29 (a gap of 10 frames)".
// Memory: one part decoded at a time (each is read whole, so a damaged part
// is refused), plus the joined file's bytes.
class SequenceJoiner {
 public:
  // `bytes`: a whole .amrg file, named `name` in errors, read with
  // `budget`. On an error nothing of it has been added.
  Status Append(const std::string& name, std::string_view bytes,
                const DecodeBudget& budget = DecodeBudget::FormatLimits());
  // The joined file's bytes (the joiner is then empty). InvalidArgument if
  // nothing was appended.
  StatusOr<std::string> Finish(JoinReport* report = nullptr);
  size_t parts() const { return parts_; }

 private:
  EncodedSequence header_;      // the joined sequence without its segments
  std::string segment_chunks_;  // theirs, as CopySegmentChunks gives them
  uint32_t segment_count_ = 0;
  std::string first_name_, last_name_;
  uint32_t first_frame_ = 0;  // of the first part
  size_t parts_ = 0;
};

// Reads every file and joins them in order (SequenceJoiner); returns the
// joined file's bytes. Errors name the file.
StatusOr<std::string> JoinFiles(const std::vector<std::string>& paths,
                                const DecodeBudget& budget = DecodeBudget::FormatLimits(),
                                JoinReport* report = nullptr);

}  // namespace amrg

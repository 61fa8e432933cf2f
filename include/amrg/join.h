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

// Appends sequences whose frames follow each other into one, without
// re-encoding: segments are moved over with their first_frame shifted, frame
// names and source bytes concatenated / summed; the result starts where the
// first part starts. Every part must agree with the first on everything but
// its frames (fps, textures, materials, frame names present or not, other
// sequence-level chunks: Equal() of the headers) and start at the frame
// where the parts before it end. Errors (InvalidArgument) are one line
// naming the part and what disagrees, e.g.
//   "b.amrg starts at frame 40 but a.amrg ends at frame 29 (a gap of 10 frames)".
class SequenceJoiner {
 public:
  // `name` names the part in errors (its file name). On an error nothing
  // of `part` has been added.
  Status Append(const std::string& name, EncodedSequence part);
  // The joined sequence (the joiner is then empty). InvalidArgument if
  // nothing was appended.
  StatusOr<EncodedSequence> Finish();
  size_t parts() const { return parts_; }

 private:
  EncodedSequence joined_;
  std::string first_name_, last_name_;
  uint32_t first_frame_ = 0;  // of the first part
  size_t parts_ = 0;
};

struct JoinReport {
  uint32_t first_frame = 0, frame_count = 0;  // of the joined sequence
  size_t segments = 0;
};

// Reads every file (ReadContainer with `budget`), joins them in order and
// returns the joined file's bytes (WriteContainer). Errors name the file.
StatusOr<std::string> JoinFiles(const std::vector<std::string>& paths,
                                const DecodeBudget& budget = DecodeBudget::FormatLimits(),
                                JoinReport* report = nullptr);

}  // namespace amrg

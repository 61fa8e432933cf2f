// Joining chunk files (include/amrg/join.h): segment chunks copied as they
// are (CopySegmentChunks), headers compared with Equal().
#include "amrg/join.h"

#include <algorithm>
#include <cstdio>

#include "amrg/io.h"
#include "bitstream.h"

namespace amrg {

namespace {

bool IsFirstFrameChunk(const ExtraChunk& chunk) { return chunk.type == kFirstFrameChunk; }

// What every part must share: the sequence without its frames, its segments
// and the record of where it starts (the encoder string may differ).
EncodedSequence SharedHeader(const EncodedSequence& s) {
  EncodedSequence h;
  h.fps = s.fps;
  h.texture = s.texture;
  h.materials = s.materials;
  h.extra_textures = s.extra_textures;
  for (const ExtraChunk& e : s.extra_chunks)
    if (!IsFirstFrameChunk(e)) h.extra_chunks.push_back(e);
  return h;
}

std::string FrameText(int64_t frame) { return "frame " + std::to_string(frame); }

}  // namespace

StatusOr<uint32_t> SequenceFirstFrame(const EncodedSequence& sequence) {
  const ExtraChunk* found = nullptr;
  for (const ExtraChunk& e : sequence.extra_chunks) {
    if (!IsFirstFrameChunk(e)) continue;
    if (found) return InvalidData(std::string("two ") + kFirstFrameChunk + " chunks (first frame of a chunk file)");
    found = &e;
  }
  if (!found) return 0u;
  internal::ByteReader reader(found->payload);
  uint32_t first = 0;
  AMRG_RETURN_IF_ERROR(reader.ReadVarintMax32(ContainerLimits::kMaxFrames, "first frame", &first));
  if (!reader.at_end())
    return InvalidData(std::string(kFirstFrameChunk) + " chunk: " + std::to_string(reader.remaining()) +
                       " bytes after the first frame");
  return first;
}

void SetSequenceFirstFrame(EncodedSequence* sequence, uint32_t first_frame) {
  auto& extras = sequence->extra_chunks;
  extras.erase(std::remove_if(extras.begin(), extras.end(), IsFirstFrameChunk), extras.end());
  if (first_frame == 0) return;
  ExtraChunk chunk;
  chunk.type = kFirstFrameChunk;
  internal::ByteWriter(&chunk.payload).PutVarint(first_frame);
  extras.insert(extras.begin(), std::move(chunk));
}

Status SequenceJoiner::Append(const std::string& name, std::string_view bytes, const DecodeBudget& budget) {
  auto read = ReadContainer(bytes, budget);
  if (!read.ok()) return Status(read.status().code(), name + ": " + read.status().message());
  EncodedSequence& part = *read;
  auto first = SequenceFirstFrame(part);
  if (!first.ok()) return InvalidArgument(name + ": " + first.status().message());
  if (parts_ > 0) {
    const int64_t expected = int64_t{first_frame_} + header_.frame_count;
    if (*first != expected) {
      const int64_t d = int64_t{*first} - expected;
      return InvalidArgument(name + " starts at " + FrameText(*first) + " but " +
                             (parts_ > 1 ? first_name_ + ".." : std::string()) + last_name_ + " ends at " +
                             FrameText(expected - 1) + " (" + (d > 0 ? "a gap of " : "an overlap of ") +
                             std::to_string(d > 0 ? d : -d) + " frames)");
    }
    if (part.fps != header_.fps) {
      char text[128];
      std::snprintf(text, sizeof text, ": fps %g differs from %g", part.fps, header_.fps);
      return InvalidArgument(name + text + " (" + first_name_ + ")");
    }
    if (part.frame_names.empty() != header_.frame_names.empty())
      return InvalidArgument(name + (part.frame_names.empty() ? " has no frame names but " : " has frame names but ") +
                             first_name_ + (part.frame_names.empty() ? " has" : " has none"));
    std::string difference;
    if (!Equal(SharedHeader(part), SharedHeader(header_), &difference))
      return InvalidArgument(name + ": " + difference + " differs from " + first_name_ + "'s");
    if (uint64_t{header_.frame_count} + part.frame_count > ContainerLimits::kMaxFrames)
      return InvalidArgument(name + ": the joined sequence would have more than " +
                             std::to_string(ContainerLimits::kMaxFrames) + " frames");
  }
  const size_t size_before = segment_chunks_.size();
  auto copied = CopySegmentChunks(bytes, segment_count_, header_.frame_count, &segment_chunks_);
  if (!copied.ok()) {
    segment_chunks_.resize(size_before);
    return Status(copied.status().code(), name + ": " + copied.status().message());
  }
  segment_count_ += *copied;
  if (parts_ == 0) {
    first_frame_ = *first;
    first_name_ = name;
    part.segments.clear();
    SetSequenceFirstFrame(&part, 0);  // set again by Finish
    header_ = std::move(part);
  } else {
    header_.frame_count += part.frame_count;
    header_.frame_names.insert(header_.frame_names.end(), std::make_move_iterator(part.frame_names.begin()),
                               std::make_move_iterator(part.frame_names.end()));
    header_.source_bytes += part.source_bytes;
  }
  last_name_ = name;
  ++parts_;
  return Status::Ok();
}

StatusOr<std::string> SequenceJoiner::Finish(JoinReport* report) {
  if (parts_ == 0) return InvalidArgument("nothing to join");
  SetSequenceFirstFrame(&header_, first_frame_);
  AMRG_ASSIGN_OR_RETURN(std::string out, WriteContainerWithSegmentChunks(header_, segment_count_, segment_chunks_));
  if (report) {
    report->first_frame = first_frame_;
    report->frame_count = header_.frame_count;
    report->segments = segment_count_;
  }
  *this = SequenceJoiner();
  return out;
}

StatusOr<std::string> JoinFiles(const std::vector<std::string>& paths, const DecodeBudget& budget,
                                JoinReport* report) {
  SequenceJoiner joiner;
  for (const std::string& path : paths) {
    AMRG_ASSIGN_OR_RETURN(std::string bytes, ReadFileMaybeGzip(path));  // its errors name the path
    AMRG_RETURN_IF_ERROR(joiner.Append(path, bytes, budget));
  }
  return joiner.Finish(report);
}

}  // namespace amrg

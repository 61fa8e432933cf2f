// Random access to an .amrg file on disk: the sequence scope (header,
// textures, materials, frame names) is read once, then any segment is read
// and decoded alone, from its own bytes. Segments are located through the
// file's frame index (FIDX, docs/FORMAT.md, since 1.3); a file without one
// (1.0-1.2) is located by walking its chunk headers, 8 bytes per chunk.
// A reader holds one segment at a time, so its memory does not grow with
// the length of the sequence.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "amrg/container.h"
#include "amrg/status.h"

namespace amrg {

// Where a segment's chunks lie in the file: from its SEGM chunk's type field
// to the next SEGM (or FIDX / END) chunk.
struct SegmentLocation {
  uint32_t first_frame = 0;
  uint32_t frame_count = 0;
  uint64_t offset = 0;
  uint64_t bytes = 0;
};

// The FIDX payload, decoded: one location per segment, in order.
struct FrameIndex {
  std::vector<SegmentLocation> segments;
};

class SequenceFile {
 public:
  // Opens `path` and reads its sequence scope and its frame index (or walks
  // its chunk headers), checking the file header, every chunk read, and the
  // END chunk. A gzip-compressed file is decompressed into memory first
  // (gzip has no random access). Errors as ReadContainer's, prefixed with
  // the path.
  static StatusOr<std::unique_ptr<SequenceFile>> Open(const std::string& path, const DecodeBudget& budget = {});
  // The same over a file's bytes in memory (tests, fuzzing, a caller that
  // has them already); errors carry no path.
  static StatusOr<std::unique_ptr<SequenceFile>> OpenBytes(std::string bytes, const DecodeBudget& budget = {});
  ~SequenceFile();
  SequenceFile(const SequenceFile&) = delete;
  SequenceFile& operator=(const SequenceFile&) = delete;

  // Everything but the segments (`segments` is empty).
  const EncodedSequence& sequence() const { return sequence_; }
  const std::vector<SegmentLocation>& segments() const { return locations_; }
  // True when the file has a frame index (FIDX).
  bool indexed() const { return indexed_; }
  // The segment that holds `frame` (< sequence().frame_count).
  uint32_t SegmentOfFrame(uint32_t frame) const;
  // Reads segment `index` (its bytes only) and decodes it exactly as
  // ReadContainer does; the segment's memory counts against the budget alone.
  StatusOr<EncodedSegment> ReadSegment(uint32_t index);
  // Bytes read from the file so far (the file header, the sequence scope,
  // the index, the END chunk and every segment read).
  uint64_t bytes_read() const { return bytes_read_; }

 private:
  SequenceFile() = default;
  Status ReadAt(uint64_t offset, uint64_t length, std::string* out);
  Status Locate();
  Status LocateByWalking(uint64_t pos, uint64_t end);

  std::string path_;
  std::FILE* file_ = nullptr;
  std::string memory_;  // the decompressed bytes of a gzip file (file_ is null then)
  uint64_t size_ = 0;
  DecodeBudget budget_;
  EncodedSequence sequence_;
  std::vector<SegmentLocation> locations_;
  bool indexed_ = false;
  uint64_t bytes_read_ = 0;
  uint32_t head_segment_count_ = 0;
};

}  // namespace amrg

// The container's chunk grammar as a parser fed one chunk at a time, shared
// by ReadContainer (the whole file in memory) and SequenceFile (random
// access: the sequence scope, then one segment at a time). Internal.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "amrg/container.h"
#include "amrg/sequence_file.h"
#include "amrg/status.h"

namespace amrg::internal {

constexpr size_t kFileHeaderBytes = 12;  // magic, major, minor, u16 reserved
constexpr size_t kChunkOverhead = 12;    // type, length, CRC
constexpr uint32_t kUnknownChunkIndex = 0xFFFFFFFFu;  // ordinal not known (random access)

struct RawChunk {
  std::string_view type;     // 4 bytes
  std::string_view payload;
  uint64_t offset = 0;       // file offset of the type field
  uint32_t index = 0;        // ordinal in the file, or kUnknownChunkIndex
  uint32_t stored_crc = 0;
  uint32_t computed_crc = 0;
};

// Checks the 12-byte file header at the start of `bytes`.
Status CheckFileHeader(std::string_view bytes, ContainerHeader* header);
// Reads the chunk at `pos` of `bytes` (framing and CRC value, no CRC check);
// `base` is the file offset of bytes[0].
Status NextChunk(std::string_view bytes, size_t pos, uint64_t base, uint32_t index, RawChunk* c);
// The chunk's length field is read from its first 8 bytes alone (random
// access walks the chunk headers of a file without a frame index).
Status ChunkHeader(std::string_view eight, uint64_t offset, std::string* type, uint32_t* length);
bool IsChunkType(const RawChunk& c, const char (&four)[5]);
// A SEGM payload's fields.
Status DecodeSegmentHeader(std::string_view payload, uint64_t offset, uint32_t* index, uint32_t* first,
                           uint32_t* count);
// An FIDX chunk (CRC already checked).
StatusOr<FrameIndex> DecodeFrameIndex(const RawChunk& c);

// The grammar of docs/FORMAT.md ("Chunk order") and every cross-chunk check,
// decoding each segment when its last chunk has been seen.
class ContainerParser {
 public:
  ContainerParser(EncodedSequence* sequence, const DecodeBudget& budget) : s_(sequence), budget_(budget) {}

  // The chunks after the file header, in file order. Returns an error for
  // the first chunk that breaks a rule (its CRC included).
  Status Feed(const RawChunk& c);
  bool ended() const { return ended_; }

  // Random access. The sequence scope: Feed every chunk before the first
  // SEGM, then EndSequenceScope at the chunk that ends it. One segment alone:
  // a parser over a sequence that holds the scope's frame count and
  // materials, BeginSegment(k, its first frame, HEAD's segment count), Feed
  // its chunks, FinishSegment, which leaves it as the only entry of
  // sequence->segments.
  Status EndSequenceScope(const RawChunk& at);
  uint32_t head_segment_count() const { return head_segment_count_; }
  void BeginSegment(uint32_t index, uint32_t first_frame, uint32_t segment_count);
  Status FinishSegment(const RawChunk& at);

 private:
  struct OpenSegment {
    RawChunk segm;
    EncodedSegment seg;
    std::optional<RawChunk> bmsh, grph, skin, trck, cuvs, sknp, fmat, corr, ptch;
  };
  struct SegmentStart {
    uint64_t offset;
    uint32_t frame_count;
  };
  Status CloseSegment();
  Status CheckIndex(const RawChunk& c, const FrameIndex& index) const;

  EncodedSequence* s_;
  DecodeBudget budget_;
  uint64_t held_ = 0;  // bytes the segments decoded so far hold (DecodeBudget::max_memory_bytes)
  uint32_t chunks_ = 0;
  uint32_t head_segment_count_ = 0;
  uint32_t next_segment_ = 0;
  uint64_t next_frame_ = 0;
  bool have_texture_ = false, have_materials_ = false, scope_checked_ = false, ended_ = false;
  bool index_seen_ = false;
  std::optional<OpenSegment> open_;
  std::vector<SegmentStart> starts_;  // every SEGM read, for the FIDX check
};

}  // namespace amrg::internal

// Random access to an .amrg file (include/amrg/sequence_file.h): the file
// header, the END chunk and the frame index are read from the two ends of
// the file, the sequence scope from its start, and each segment from its
// own byte range, all through the container's own parser.
#include "amrg/sequence_file.h"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "amrg/io.h"
#include "bitstream.h"
#include "container_parser.h"

namespace amrg {

using internal::ChunkHeader;
using internal::ContainerParser;
using internal::IsChunkType;
using internal::kChunkOverhead;
using internal::kFileHeaderBytes;
using internal::kUnknownChunkIndex;
using internal::NextChunk;
using internal::RawChunk;

namespace {

// The largest SEGM payload the grammar allows (three VARUIs of ≤ 2^20).
constexpr uint32_t kMaxSegmentHeaderBytes = 15;

bool IsGzip(std::string_view two) { return two.size() >= 2 && two[0] == '\x1f' && two[1] == '\x8b'; }

}  // namespace

SequenceFile::~SequenceFile() {
  if (file_) std::fclose(file_);
}

StatusOr<std::unique_ptr<SequenceFile>> SequenceFile::Open(const std::string& path, const DecodeBudget& budget) {
  std::unique_ptr<SequenceFile> f(new SequenceFile());
  f->path_ = path;
  f->budget_ = budget;
  f->file_ = std::fopen(path.c_str(), "rb");
  if (!f->file_) return IoError("cannot open " + path + ": " + std::strerror(errno));
  if (fseeko(f->file_, 0, SEEK_END) != 0) return IoError("cannot seek in " + path + ": " + std::strerror(errno));
  const off_t size = ftello(f->file_);
  if (size < 0) return IoError("cannot seek in " + path + ": " + std::strerror(errno));
  f->size_ = static_cast<uint64_t>(size);
  std::string two;
  AMRG_RETURN_IF_ERROR(f->ReadAt(0, std::min<uint64_t>(2, f->size_), &two));
  if (IsGzip(two)) {  // no random access into a gzip stream: decompressed whole
    std::fclose(f->file_);
    f->file_ = nullptr;
    AMRG_ASSIGN_OR_RETURN(f->memory_, ReadFileMaybeGzip(path, budget.max_memory_bytes));
    f->size_ = f->memory_.size();
  }
  const Status located = f->Locate();
  if (!located.ok()) return Status(located.code(), path + ": " + located.message());
  return f;
}

StatusOr<std::unique_ptr<SequenceFile>> SequenceFile::OpenBytes(std::string bytes, const DecodeBudget& budget) {
  std::unique_ptr<SequenceFile> f(new SequenceFile());
  f->budget_ = budget;
  f->memory_ = std::move(bytes);
  f->size_ = f->memory_.size();
  AMRG_RETURN_IF_ERROR(f->Locate());
  return f;
}

Status SequenceFile::ReadAt(uint64_t offset, uint64_t length, std::string* out) {
  if (offset > size_ || length > size_ - offset)
    return InvalidData("truncated: " + std::to_string(length) + " bytes at offset " + std::to_string(offset) +
                       " run past the end of the file (" + std::to_string(size_) + " bytes)");
  bytes_read_ += length;
  if (!file_) {
    out->assign(memory_, static_cast<size_t>(offset), static_cast<size_t>(length));
    return Status::Ok();
  }
  out->resize(static_cast<size_t>(length));
  if (fseeko(file_, static_cast<off_t>(offset), SEEK_SET) != 0 ||
      std::fread(out->data(), 1, out->size(), file_) != out->size())
    return IoError("cannot read " + std::to_string(length) + " bytes at offset " + std::to_string(offset));
  return Status::Ok();
}

Status SequenceFile::Locate() {
  std::string bytes;
  AMRG_RETURN_IF_ERROR(ReadAt(0, std::min<uint64_t>(kFileHeaderBytes, size_), &bytes));
  ContainerHeader header;
  AMRG_RETURN_IF_ERROR(internal::CheckFileHeader(bytes, &header));
  if (size_ < kFileHeaderBytes + 2 * kChunkOverhead)
    return InvalidData("truncated: a file of " + std::to_string(size_) + " bytes has no room for HEAD and END");

  // The END chunk: the last 12 bytes.
  const uint64_t end = size_ - kChunkOverhead;
  AMRG_RETURN_IF_ERROR(ReadAt(end, kChunkOverhead, &bytes));
  RawChunk last;
  AMRG_RETURN_IF_ERROR(NextChunk(bytes, 0, end, kUnknownChunkIndex, &last));
  if (!IsChunkType(last, "END ") || !last.payload.empty() || last.stored_crc != last.computed_crc)
    return InvalidData("truncated or damaged: the file does not end with an END chunk (offset " + std::to_string(end) +
                       ")");

  // The frame index, found from its trailer: the 4 bytes before its CRC.
  FrameIndex index;
  if (end >= kFileHeaderBytes + 2 * kChunkOverhead + 4) {
    AMRG_RETURN_IF_ERROR(ReadAt(end - 8, 4, &bytes));
    const uint32_t trailer = static_cast<uint32_t>(static_cast<uint8_t>(bytes[0])) |
                             static_cast<uint32_t>(static_cast<uint8_t>(bytes[1])) << 8 |
                             static_cast<uint32_t>(static_cast<uint8_t>(bytes[2])) << 16 |
                             static_cast<uint32_t>(static_cast<uint8_t>(bytes[3])) << 24;
    if (uint64_t{trailer} + kChunkOverhead + kFileHeaderBytes + kChunkOverhead <= end) {
      const uint64_t candidate = end - kChunkOverhead - trailer;
      AMRG_RETURN_IF_ERROR(ReadAt(candidate, 8, &bytes));
      std::string type;
      uint32_t length = 0;
      if (ChunkHeader(bytes, candidate, &type, &length).ok() && type == "FIDX" && length == trailer) {
        AMRG_RETURN_IF_ERROR(ReadAt(candidate, kChunkOverhead + length, &bytes));
        RawChunk c;
        AMRG_RETURN_IF_ERROR(NextChunk(bytes, 0, candidate, kUnknownChunkIndex, &c));
        if (c.stored_crc != c.computed_crc)
          return InvalidData("chunk FIDX at offset " + std::to_string(candidate) + ": CRC mismatch");
        AMRG_ASSIGN_OR_RETURN(index, internal::DecodeFrameIndex(c));
        const SegmentLocation& l = index.segments.back();
        if (l.offset + l.bytes != candidate)
          return InvalidData("chunk FIDX at offset " + std::to_string(candidate) +
                             ": its last segment ends at offset " + std::to_string(l.offset + l.bytes));
        indexed_ = true;
      }
    }
  }

  // The sequence scope: every chunk before the first SEGM, through the parser.
  ContainerParser parser(&sequence_, budget_);
  const uint64_t scope_end = indexed_ ? index.segments.front().offset : end;
  uint64_t pos = kFileHeaderBytes;
  for (uint32_t ordinal = 0;; ++ordinal) {
    if (pos >= scope_end && indexed_) break;
    AMRG_RETURN_IF_ERROR(ReadAt(pos, 8, &bytes));
    std::string type;
    uint32_t length = 0;
    AMRG_RETURN_IF_ERROR(ChunkHeader(bytes, pos, &type, &length));
    if (ordinal > 0 && (type == "SEGM" || type == "FIDX" || type == "END ")) break;
    if (pos + kChunkOverhead + length > scope_end)
      return InvalidData("truncated: chunk " + type + " at offset " + std::to_string(pos) + " runs past offset " +
                         std::to_string(scope_end));
    AMRG_RETURN_IF_ERROR(ReadAt(pos, kChunkOverhead + length, &bytes));
    RawChunk c;
    AMRG_RETURN_IF_ERROR(NextChunk(bytes, 0, pos, ordinal, &c));
    AMRG_RETURN_IF_ERROR(parser.Feed(c));
    pos += kChunkOverhead + length;
  }
  if (pos != scope_end && indexed_)
    return InvalidData("the frame index's first segment starts at offset " + std::to_string(scope_end) +
                       ", the sequence's chunks end at " + std::to_string(pos));
  RawChunk at;
  at.type = "SEGM";
  at.offset = pos;
  at.index = kUnknownChunkIndex;
  AMRG_RETURN_IF_ERROR(parser.EndSequenceScope(at));
  head_segment_count_ = parser.head_segment_count();

  if (indexed_) {
    locations_ = std::move(index.segments);
  } else {
    AMRG_RETURN_IF_ERROR(LocateByWalking(pos, end));
  }
  uint64_t frames = 0;
  for (const SegmentLocation& l : locations_) frames += l.frame_count;
  if (locations_.size() != head_segment_count_ || frames != sequence_.frame_count)
    return InvalidData(std::string(indexed_ ? "the frame index holds " : "the file holds ") +
                       std::to_string(locations_.size()) + " segments of " + std::to_string(frames) +
                       " frames; HEAD says " + std::to_string(head_segment_count_) + " of " +
                       std::to_string(sequence_.frame_count));
  return Status::Ok();
}

// A file without a frame index: its chunk headers, from the first SEGM to END.
Status SequenceFile::LocateByWalking(uint64_t pos, uint64_t end) {
  std::string bytes;
  while (pos < end) {
    AMRG_RETURN_IF_ERROR(ReadAt(pos, 8, &bytes));
    std::string type;
    uint32_t length = 0;
    AMRG_RETURN_IF_ERROR(ChunkHeader(bytes, pos, &type, &length));
    if (pos + kChunkOverhead + length > end)
      return InvalidData("truncated: chunk " + type + " at offset " + std::to_string(pos) +
                         " runs into the END chunk at " + std::to_string(end));
    if (type == "END ") return InvalidData("an END chunk at offset " + std::to_string(pos) + " before the last");
    if (type == "SEGM") {
      if (locations_.size() >= head_segment_count_)
        return InvalidData("chunk SEGM at offset " + std::to_string(pos) + ": more segments than HEAD's " +
                           std::to_string(head_segment_count_));
      if (length > kMaxSegmentHeaderBytes)
        return InvalidData("chunk SEGM at offset " + std::to_string(pos) + ": payload of " + std::to_string(length) +
                           " bytes");
      AMRG_RETURN_IF_ERROR(ReadAt(pos + 8, length, &bytes));
      uint32_t segment = 0, first = 0, count = 0;
      AMRG_RETURN_IF_ERROR(internal::DecodeSegmentHeader(bytes, pos + 8, &segment, &first, &count));
      if (!locations_.empty()) locations_.back().bytes = pos - locations_.back().offset;
      SegmentLocation l;
      l.first_frame = first;
      l.frame_count = count;
      l.offset = pos;
      locations_.push_back(l);
    } else if (locations_.empty()) {
      return InvalidData("chunk " + type + " at offset " + std::to_string(pos) + " before the first SEGM");
    }
    pos += kChunkOverhead + length;
  }
  if (!locations_.empty()) locations_.back().bytes = end - locations_.back().offset;
  // The SEGM chunks' own fields are checked when a segment is read; the
  // frames must still follow each other for SegmentOfFrame.
  uint64_t next = 0;
  for (const SegmentLocation& l : locations_) {
    if (l.first_frame != next || l.frame_count == 0)
      return InvalidData("chunk SEGM at offset " + std::to_string(l.offset) + ": segment frames [" +
                         std::to_string(l.first_frame) + ", +" + std::to_string(l.frame_count) +
                         ") do not continue at frame " + std::to_string(next));
    next += l.frame_count;
  }
  return Status::Ok();
}

uint32_t SequenceFile::SegmentOfFrame(uint32_t frame) const {
  auto it = std::upper_bound(locations_.begin(), locations_.end(), frame,
                             [](uint32_t f, const SegmentLocation& l) { return f < l.first_frame; });
  return it == locations_.begin() ? 0 : static_cast<uint32_t>(it - locations_.begin() - 1);
}

StatusOr<EncodedSegment> SequenceFile::ReadSegment(uint32_t index) {
  if (index >= locations_.size())
    return InvalidArgument("segment " + std::to_string(index) + " of a file of " +
                           std::to_string(locations_.size()));
  const SegmentLocation& l = locations_[index];
  auto fail = [&](const Status& s) { return path_.empty() ? s : Status(s.code(), path_ + ": " + s.message()); };
  std::string bytes;
  Status st = ReadAt(l.offset, l.bytes, &bytes);
  if (!st.ok()) return fail(st);
  // The sequence scope a segment's chunks are checked against.
  EncodedSequence scope;
  scope.frame_count = sequence_.frame_count;
  scope.materials = sequence_.materials;
  ContainerParser parser(&scope, budget_);
  parser.BeginSegment(index, l.first_frame, head_segment_count_);
  RawChunk c;
  for (size_t pos = 0; pos < bytes.size(); pos += kChunkOverhead + c.payload.size()) {
    st = NextChunk(bytes, pos, l.offset, kUnknownChunkIndex, &c);
    if (!st.ok()) return fail(st);
    const bool segm = IsChunkType(c, "SEGM");
    if ((pos == 0) != segm || IsChunkType(c, "FIDX") || IsChunkType(c, "END "))
      return fail(InvalidData("chunk " + std::string(c.type) + " at offset " + std::to_string(c.offset) +
                              (pos == 0 ? ": segment " + std::to_string(index) + " does not start with SEGM"
                                        : ": inside segment " + std::to_string(index) + "'s bytes")));
    st = parser.Feed(c);
    if (!st.ok()) return fail(st);
  }
  st = parser.FinishSegment(c);
  if (!st.ok()) return fail(st);
  EncodedSegment segment = std::move(scope.segments.front());
  if (segment.frame_count != l.frame_count)
    return fail(InvalidData("segment " + std::to_string(index) + " has " + std::to_string(segment.frame_count) +
                            " frames, the frame index says " + std::to_string(l.frame_count)));
  return segment;
}

}  // namespace amrg

// Fuzz target: .amrg bytes → ReadContainer → BindSegments → DecodeFrame of
// every frame with both reconstruction methods (what amrg-decode does).
// Must never crash, hang or allocate beyond docs/FORMAT.md §"Limits"; every
// decoded frame must be a consistent mesh.
//
// Every chunk carries a CRC-32, so almost every mutation would stop at the
// CRC check. The input is therefore read twice: as it is (framing and CRC
// checks), and with the CRC of every chunk recomputed, so that mutated
// payloads reach the payload decoders (the PNG fuzzers' trick).
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/join.h"
#include "amrg/sequence_file.h"
#include "fuzz_util.h"

namespace {
// A corrupted frame count can name up to ContainerLimits::kMaxFrames frames
// with a tiny mesh; decoding a prefix keeps one run short. The seeds have
// fewer frames, so they are decoded whole.
constexpr uint32_t kMaxDecodedFrames = 64;

uint32_t GetU32(const std::string& b, size_t pos) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<uint8_t>(b[pos + i])) << (8 * i);
  return v;
}

// The bytes with the CRC of every complete chunk recomputed (the 12-byte
// header, then type, length, payload, CRC; up to the first chunk that does
// not fit).
std::string WithValidCrcs(std::string b) {
  size_t pos = 12;
  while (pos + 8 <= b.size()) {
    const uint32_t length = GetU32(b, pos + 4);
    if (length > b.size() - pos - 8 || b.size() - pos - 8 - length < 4) break;
    uLong crc = crc32(0L, Z_NULL, 0);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(b.data() + pos), 4);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(b.data() + pos + 8), length);
    for (int i = 0; i < 4; ++i) b[pos + 8 + length + i] = static_cast<char>((crc >> (8 * i)) & 0xFF);
    pos += 12 + length;
  }
  return b;
}

// Random access (SequenceFile) over the same bytes: every segment it reads
// must be ReadContainer's, and a file ReadContainer accepts it must accept.
void ReadEverySegment(std::string_view bytes, const amrg::StatusOr<amrg::EncodedSequence>& whole) {
  using namespace amrg;
  auto file = SequenceFile::OpenBytes(std::string(bytes));
  if (!file.ok()) {
    AMRG_FUZZ_CHECK(!whole.ok() && !file.status().message().empty());
    return;
  }
  AMRG_FUZZ_CHECK((*file)->sequence().segments.empty());
  for (uint32_t k = 0; k < (*file)->segments().size(); ++k) {
    StatusOr<EncodedSegment> segment = (*file)->ReadSegment(k);
    if (!whole.ok()) continue;
    AMRG_FUZZ_CHECK(segment.ok() && k < whole->segments.size());
    EncodedSequence a, b;
    a.segments.push_back(std::move(segment).value());
    b.segments.push_back(whole->segments[k]);
    AMRG_FUZZ_CHECK(Equal(a, b));
  }
  if (whole.ok()) AMRG_FUZZ_CHECK((*file)->segments().size() == whole->segments.size());
}

void DecodeAll(std::string_view bytes) {
  using namespace amrg;
  (void)ListChunks(bytes);
  (void)ReadContainerHeader(bytes);
  StatusOr<EncodedSequence> sequence = ReadContainer(bytes);
  ReadEverySegment(bytes, sequence);
  if (!sequence.ok()) {
    AMRG_FUZZ_CHECK(!sequence.status().message().empty());
    return;
  }
  // The chunk record amrg-cat reads (join.h): any payload, an error or a value.
  StatusOr<uint32_t> first_frame = SequenceFirstFrame(*sequence);
  AMRG_FUZZ_CHECK(first_frame.ok() || !first_frame.status().message().empty());
  if (!BindSegments(*sequence).ok()) return;
  const uint32_t frames = sequence->frame_count < kMaxDecodedFrames ? sequence->frame_count : kMaxDecodedFrames;
  for (uint32_t t = 0; t < frames; ++t) {
    for (ReconstructMethod method : {ReconstructMethod::kSkin, ReconstructMethod::kPaper}) {
      StatusOr<Frame> frame = DecodeFrame(*sequence, t, method);
      if (!frame.ok()) continue;
      fuzz::CheckFrameInvariants(*frame);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string raw(reinterpret_cast<const char*>(data), size);
  DecodeAll(raw);
  const std::string fixed = WithValidCrcs(raw);
  if (fixed != raw) DecodeAll(fixed);
  return 0;
}

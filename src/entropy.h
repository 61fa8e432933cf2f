// Internal: the one entropy coder of amrg, an adaptive binary range coder.
//
// The coder (docs/FORMAT.md §"Arithmetic-coded streams" specifies it
// exactly, as decoder pseudo-code):
// - 32-bit range, carry-propagating encoder with a one-byte cache; the
//   encoder flushes 5 bytes, the decoder starts by reading 5 bytes.
// - Each adaptive binary decision has a 12-bit probability of a 0 bit, p in
//   [31, 4065], initial 2048; after a 0: p += (4096 - p) >> 5, after a 1:
//   p -= p >> 5. Fixed-probability ("direct") bits halve the range.
// - Integers are binarised Elias-gamma style: a zero flag, a sign, the
//   exponent e = floor(log2 |v|) in unary (one adaptive context per position,
//   no terminator at kMaxExponent), then the e mantissa bits below the
//   leading one: the first with an adaptive context per e, the rest direct.
//
// Decoding never fails structurally: any byte sequence decodes into values
// inside the model's range, and reading past the end yields zero bytes and is
// counted. Callers validate the decoded values and call Finish(), which fails
// unless the decoder consumed exactly the stream's bytes: a valid stream is
// always consumed exactly.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "amrg/status.h"

namespace amrg::internal {

struct BitModel {
  uint16_t p = 2048;  // probability of a 0 bit, in 1/4096
};

class RangeEncoder {
 public:
  void EncodeBit(BitModel* model, int bit);
  // The low `nbits` bits of `value` (nbits <= 64), most significant first.
  void EncodeDirect(uint64_t value, int nbits);
  // Flushes and returns the stream. The encoder must not be used afterwards.
  std::string Finish();

 private:
  void ShiftLow();
  void Normalize() {
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      ShiftLow();
    }
  }
  uint64_t low_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  uint8_t cache_ = 0;
  uint64_t cache_size_ = 1;
  std::string out_;
};

class RangeDecoder {
 public:
  explicit RangeDecoder(std::string_view data);
  int DecodeBit(BitModel* model);
  uint64_t DecodeDirect(int nbits);
  // Bytes read so far, including zero bytes read past the end.
  uint64_t consumed() const { return pos_; }
  bool overrun() const { return pos_ > data_.size(); }
  // OK iff exactly all bytes were consumed; `what` names the stream.
  Status Finish(const char* what) const;

 private:
  uint8_t NextByte() {
    const uint8_t b = pos_ < data_.size() ? static_cast<uint8_t>(data_[pos_]) : 0;
    ++pos_;
    return b;
  }
  void Normalize() {
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      code_ = (code_ << 8) | NextByte();
    }
  }
  std::string_view data_;
  uint64_t pos_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  uint32_t code_ = 0;
};

// Adaptive model of a signed or unsigned integer, |v| < 2^(kMaxExponent+1).
struct IntModel {
  static constexpr int kMaxExponent = 40;
  BitModel zero;
  BitModel sign;
  BitModel exponent[kMaxExponent];
  BitModel mantissa[kMaxExponent + 1];
};
constexpr int64_t kMaxCodedMagnitude = (int64_t{1} << (IntModel::kMaxExponent + 1)) - 1;

// Precondition: |v| <= kMaxCodedMagnitude (asserted; callers range-check).
void EncodeSigned(RangeEncoder* enc, IntModel* model, int64_t v);
int64_t DecodeSigned(RangeDecoder* dec, IntModel* model);
void EncodeUnsigned(RangeEncoder* enc, IntModel* model, uint64_t v);
uint64_t DecodeUnsigned(RangeDecoder* dec, IntModel* model);

// Bound on how many coded items a stream of `stream_bytes` may claim to hold,
// checked before allocating for them: items <= 1024 * stream_bytes + 4096.
// Every item costs at least one adaptive decision, and a decision at least
// -log2(4065/4096) = 0.011 bits, so every valid stream satisfies it.
Status CheckItemDensity(uint64_t items, size_t stream_bytes, const char* what);

// Approximate cost in bits of coding v with a fresh model (encoder-side
// decisions only; never affects the bitstream's interpretation).
double EstimateSignedBits(int64_t v);

// Symbols 0 .. 2^kBits-1 as a binary tree of adaptive decisions, MSB first.
template <int kBits>
struct SymbolModel {
  BitModel node[1 << kBits];
};

template <int kBits>
void EncodeSymbol(RangeEncoder* enc, SymbolModel<kBits>* model, uint32_t symbol) {
  uint32_t ctx = 1;
  for (int i = kBits - 1; i >= 0; --i) {
    const int bit = static_cast<int>((symbol >> i) & 1);
    enc->EncodeBit(&model->node[ctx], bit);
    ctx = (ctx << 1) | static_cast<uint32_t>(bit);
  }
}

template <int kBits>
uint32_t DecodeSymbol(RangeDecoder* dec, SymbolModel<kBits>* model) {
  uint32_t ctx = 1;
  for (int i = 0; i < kBits; ++i) ctx = (ctx << 1) | static_cast<uint32_t>(dec->DecodeBit(&model->node[ctx]));
  return ctx - (1u << kBits);
}

}  // namespace amrg::internal

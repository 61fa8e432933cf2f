#include "entropy.h"

#include <cassert>
#include <cmath>

namespace amrg::internal {
namespace {

constexpr int kProbBits = 12;
constexpr int kAdaptShift = 5;
constexpr uint32_t kProbOne = 1u << kProbBits;

int FloorLog2(uint64_t v) {  // v > 0
  return 63 - __builtin_clzll(v);
}

}  // namespace

// ---- encoder ----

void RangeEncoder::ShiftLow() {
  // A byte is final once no carry can reach it: either the top byte of low_
  // is below 0xFF, or a carry has just happened (bit 32 set).
  if (static_cast<uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
    const uint8_t carry = static_cast<uint8_t>(low_ >> 32);
    uint8_t byte = cache_;
    do {
      out_.push_back(static_cast<char>(static_cast<uint8_t>(byte + carry)));
      byte = 0xFF;
    } while (--cache_size_ != 0);
    cache_ = static_cast<uint8_t>(low_ >> 24);
  }
  ++cache_size_;
  low_ = (low_ & 0x00FFFFFFu) << 8;
}

void RangeEncoder::EncodeBit(BitModel* model, int bit) {
  const uint32_t bound = (range_ >> kProbBits) * model->p;
  if (bit == 0) {
    range_ = bound;
    model->p = static_cast<uint16_t>(model->p + ((kProbOne - model->p) >> kAdaptShift));
  } else {
    low_ += bound;
    range_ -= bound;
    model->p = static_cast<uint16_t>(model->p - (model->p >> kAdaptShift));
  }
  Normalize();
}

void RangeEncoder::EncodeDirect(uint64_t value, int nbits) {
  for (int i = nbits - 1; i >= 0; --i) {
    range_ >>= 1;
    if ((value >> i) & 1) low_ += range_;
    Normalize();
  }
}

std::string RangeEncoder::Finish() {
  for (int i = 0; i < 5; ++i) ShiftLow();
  return std::move(out_);
}

// ---- decoder ----

RangeDecoder::RangeDecoder(std::string_view data) : data_(data) {
  for (int i = 0; i < 5; ++i) code_ = (code_ << 8) | NextByte();
}

int RangeDecoder::DecodeBit(BitModel* model) {
  const uint32_t bound = (range_ >> kProbBits) * model->p;
  int bit;
  if (code_ < bound) {
    range_ = bound;
    model->p = static_cast<uint16_t>(model->p + ((kProbOne - model->p) >> kAdaptShift));
    bit = 0;
  } else {
    code_ -= bound;
    range_ -= bound;
    model->p = static_cast<uint16_t>(model->p - (model->p >> kAdaptShift));
    bit = 1;
  }
  Normalize();
  return bit;
}

uint64_t RangeDecoder::DecodeDirect(int nbits) {
  uint64_t v = 0;
  for (int i = 0; i < nbits; ++i) {
    range_ >>= 1;
    int bit = 0;
    if (code_ >= range_) {
      code_ -= range_;
      bit = 1;
    }
    v = (v << 1) | static_cast<uint64_t>(bit);
    Normalize();
  }
  return v;
}

Status RangeDecoder::Finish(const char* what) const {
  if (pos_ == data_.size()) return Status::Ok();
  if (pos_ > data_.size()) {
    return InvalidData(std::string(what) + ": arithmetic-coded stream ends early (" +
                       std::to_string(data_.size()) + " bytes, decoding needs more)");
  }
  return InvalidData(std::string(what) + ": arithmetic-coded stream has " +
                     std::to_string(data_.size() - pos_) + " unused trailing byte(s)");
}

// ---- integers ----

namespace {

void EncodeMagnitude(RangeEncoder* enc, IntModel* model, uint64_t m) {  // m >= 1
  const int e = FloorLog2(m);
  for (int i = 0; i < e; ++i) enc->EncodeBit(&model->exponent[i], 1);
  if (e < IntModel::kMaxExponent) enc->EncodeBit(&model->exponent[e], 0);
  if (e >= 1) {
    enc->EncodeBit(&model->mantissa[e], static_cast<int>((m >> (e - 1)) & 1));
    if (e >= 2) enc->EncodeDirect(m, e - 1);
  }
}

uint64_t DecodeMagnitude(RangeDecoder* dec, IntModel* model) {
  int e = 0;
  while (e < IntModel::kMaxExponent && dec->DecodeBit(&model->exponent[e]) == 1) ++e;
  uint64_t m = 1;
  if (e >= 1) {
    m = (m << 1) | static_cast<uint64_t>(dec->DecodeBit(&model->mantissa[e]));
    if (e >= 2) m = (m << (e - 1)) | dec->DecodeDirect(e - 1);
  }
  return m;
}

}  // namespace

void EncodeSigned(RangeEncoder* enc, IntModel* model, int64_t v) {
  assert(v >= -kMaxCodedMagnitude && v <= kMaxCodedMagnitude);
  if (v == 0) {
    enc->EncodeBit(&model->zero, 1);
    return;
  }
  enc->EncodeBit(&model->zero, 0);
  enc->EncodeBit(&model->sign, v < 0 ? 1 : 0);
  EncodeMagnitude(enc, model, static_cast<uint64_t>(v < 0 ? -v : v));
}

int64_t DecodeSigned(RangeDecoder* dec, IntModel* model) {
  if (dec->DecodeBit(&model->zero) == 1) return 0;
  const int negative = dec->DecodeBit(&model->sign);
  const int64_t m = static_cast<int64_t>(DecodeMagnitude(dec, model));
  return negative ? -m : m;
}

void EncodeUnsigned(RangeEncoder* enc, IntModel* model, uint64_t v) {
  assert(v <= static_cast<uint64_t>(kMaxCodedMagnitude));
  if (v == 0) {
    enc->EncodeBit(&model->zero, 1);
    return;
  }
  enc->EncodeBit(&model->zero, 0);
  EncodeMagnitude(enc, model, v);
}

uint64_t DecodeUnsigned(RangeDecoder* dec, IntModel* model) {
  if (dec->DecodeBit(&model->zero) == 1) return 0;
  return DecodeMagnitude(dec, model);
}

Status CheckItemDensity(uint64_t items, size_t stream_bytes, const char* what) {
  const uint64_t max_items = 1024 * static_cast<uint64_t>(stream_bytes) + 4096;
  if (items <= max_items) return Status::Ok();
  return InvalidData(std::string(what) + ": " + std::to_string(items) + " items cannot fit in a " +
                     std::to_string(stream_bytes) + "-byte arithmetic-coded stream (at most " +
                     std::to_string(max_items) + ")");
}

double EstimateSignedBits(int64_t v) {
  // 1 for 0, else 2 floor(log2 |v|) + 3; without a comparison, since it runs
  // for every residual of every candidate predictor (EncodeTracks).
  const uint64_t sign = static_cast<uint64_t>(v >> 63);  // all ones when v < 0
  const uint64_t m = (static_cast<uint64_t>(v) ^ sign) - sign;
  const uint64_t nonzero = (m | (0 - m)) >> 63;
  return 1.0 + static_cast<double>(nonzero) * (2.0 * FloorLog2(m | 1) + 2.0);
}

}  // namespace amrg::internal

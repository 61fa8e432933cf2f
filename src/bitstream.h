// Internal: byte-level writer and bounds-checked reader for the .amrg format.
//
// All multi-byte integers are little-endian. Varints are LEB128 (7 bits per
// byte, low group first, high bit = "more"); a u64 varint takes at most 10
// bytes and the reader rejects overlong or overflowing encodings, so each
// value has exactly one encoding. Signed varints are zigzag-mapped first.
//
// Every ByteReader read returns a Status; a failed read leaves the reader
// where it was. Offsets in messages are absolute file offsets (the reader is
// constructed with the offset of its first byte).
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "amrg/status.h"

namespace amrg::internal {

constexpr uint64_t ZigZagEncode(int64_t v) {
  return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63);
}
constexpr int64_t ZigZagDecode(uint64_t u) {
  return static_cast<int64_t>(u >> 1) ^ -static_cast<int64_t>(u & 1);
}

class ByteWriter {
 public:
  explicit ByteWriter(std::string* out) : out_(out) {}

  void PutU8(uint8_t v) { out_->push_back(static_cast<char>(v)); }
  void PutU16(uint16_t v) { PutLe(v, 2); }
  void PutU32(uint32_t v) { PutLe(v, 4); }
  void PutU64(uint64_t v) { PutLe(v, 8); }
  void PutF64(double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    PutU64(bits);
  }
  void PutVarint(uint64_t v);
  void PutSignedVarint(int64_t v) { PutVarint(ZigZagEncode(v)); }
  void PutBytes(std::string_view bytes) { out_->append(bytes.data(), bytes.size()); }
  // varint length, then the bytes.
  void PutString(std::string_view s) {
    PutVarint(s.size());
    PutBytes(s);
  }
  size_t size() const { return out_->size(); }

 private:
  void PutLe(uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out_->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  }
  std::string* out_;
};

class ByteReader {
 public:
  // `base_offset` is the absolute file offset of data[0], used in messages.
  explicit ByteReader(std::string_view data, uint64_t base_offset = 0)
      : data_(data), base_(base_offset) {}

  Status ReadU8(uint8_t* v);
  Status ReadU16(uint16_t* v);
  Status ReadU32(uint32_t* v);
  Status ReadU64(uint64_t* v);
  Status ReadF64(double* v);
  Status ReadVarint(uint64_t* v);
  Status ReadSignedVarint(int64_t* v);
  // A varint that must not exceed `max`; `what` names the field in the error.
  Status ReadVarintMax(uint64_t max, const char* what, uint64_t* v);
  Status ReadVarintMax32(uint32_t max, const char* what, uint32_t* v);
  // `n` raw bytes, as a view into the input (no copy).
  Status ReadBytes(uint64_t n, std::string_view* out);
  // varint length (≤ max_length), then that many bytes.
  Status ReadString(uint64_t max_length, const char* what, std::string* out);

  size_t remaining() const { return data_.size() - pos_; }
  size_t position() const { return pos_; }          // relative to data[0]
  uint64_t offset() const { return base_ + pos_; }  // absolute
  bool at_end() const { return pos_ == data_.size(); }
  std::string_view rest() const { return data_.substr(pos_); }
  // Skips everything left (after a sub-stream consumed it by other means).
  void SkipToEnd() { pos_ = data_.size(); }

  // "truncated: <what> needs N bytes at offset X, M left"
  Status Truncated(const char* what, uint64_t needed) const;
  // "<message> at offset X"
  Status Invalid(const std::string& message) const;

 private:
  Status ReadLe(int bytes, uint64_t* v);
  std::string_view data_;
  uint64_t base_;
  size_t pos_ = 0;
};

}  // namespace amrg::internal

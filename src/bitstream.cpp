#include "bitstream.h"

namespace amrg::internal {

void ByteWriter::PutVarint(uint64_t v) {
  while (v >= 0x80) {
    out_->push_back(static_cast<char>((v & 0x7F) | 0x80));
    v >>= 7;
  }
  out_->push_back(static_cast<char>(v));
}

Status ByteReader::Truncated(const char* what, uint64_t needed) const {
  return InvalidData("truncated: " + std::string(what) + " needs " + std::to_string(needed) +
                     " byte(s) at offset " + std::to_string(offset()) + ", " +
                     std::to_string(remaining()) + " left");
}

Status ByteReader::Invalid(const std::string& message) const {
  return InvalidData(message + " at offset " + std::to_string(offset()));
}

Status ByteReader::ReadLe(int bytes, uint64_t* v) {
  if (remaining() < static_cast<size_t>(bytes)) return Truncated("integer", bytes);
  uint64_t r = 0;
  for (int i = 0; i < bytes; ++i) {
    r |= static_cast<uint64_t>(static_cast<uint8_t>(data_[pos_ + i])) << (8 * i);
  }
  pos_ += bytes;
  *v = r;
  return Status::Ok();
}

Status ByteReader::ReadU8(uint8_t* v) {
  uint64_t r = 0;
  AMRG_RETURN_IF_ERROR(ReadLe(1, &r));
  *v = static_cast<uint8_t>(r);
  return Status::Ok();
}

Status ByteReader::ReadU16(uint16_t* v) {
  uint64_t r = 0;
  AMRG_RETURN_IF_ERROR(ReadLe(2, &r));
  *v = static_cast<uint16_t>(r);
  return Status::Ok();
}

Status ByteReader::ReadU32(uint32_t* v) {
  uint64_t r = 0;
  AMRG_RETURN_IF_ERROR(ReadLe(4, &r));
  *v = static_cast<uint32_t>(r);
  return Status::Ok();
}

Status ByteReader::ReadU64(uint64_t* v) { return ReadLe(8, v); }

Status ByteReader::ReadF64(double* v) {
  uint64_t bits = 0;
  AMRG_RETURN_IF_ERROR(ReadLe(8, &bits));
  std::memcpy(v, &bits, sizeof bits);
  return Status::Ok();
}

Status ByteReader::ReadVarint(uint64_t* v) {
  uint64_t r = 0;
  size_t p = pos_;
  for (int i = 0; i < 10; ++i) {
    if (p >= data_.size()) return Truncated("varint", p - pos_ + 1);
    const uint8_t b = static_cast<uint8_t>(data_[p++]);
    if (i == 9 && b > 1) return Invalid("varint overflows 64 bits");
    r |= static_cast<uint64_t>(b & 0x7F) << (7 * i);
    if ((b & 0x80) == 0) {
      // One encoding per value: a final zero group after the first byte is overlong.
      if (b == 0 && i > 0) return Invalid("overlong varint");
      pos_ = p;
      *v = r;
      return Status::Ok();
    }
  }
  return Invalid("varint longer than 10 bytes");
}

Status ByteReader::ReadSignedVarint(int64_t* v) {
  uint64_t u;
  AMRG_RETURN_IF_ERROR(ReadVarint(&u));
  *v = ZigZagDecode(u);
  return Status::Ok();
}

Status ByteReader::ReadVarintMax(uint64_t max, const char* what, uint64_t* v) {
  const size_t start = pos_;
  uint64_t r = 0;
  AMRG_RETURN_IF_ERROR(ReadVarint(&r));
  if (r > max) {
    pos_ = start;
    return Invalid(std::string(what) + " " + std::to_string(r) + " exceeds the limit " +
                   std::to_string(max));
  }
  *v = r;
  return Status::Ok();
}

Status ByteReader::ReadVarintMax32(uint32_t max, const char* what, uint32_t* v) {
  uint64_t r = 0;
  AMRG_RETURN_IF_ERROR(ReadVarintMax(max, what, &r));
  *v = static_cast<uint32_t>(r);
  return Status::Ok();
}

Status ByteReader::ReadBytes(uint64_t n, std::string_view* out) {
  if (n > remaining()) return Truncated("byte string", n);
  *out = data_.substr(pos_, static_cast<size_t>(n));
  pos_ += static_cast<size_t>(n);
  return Status::Ok();
}

Status ByteReader::ReadString(uint64_t max_length, const char* what, std::string* out) {
  const size_t start = pos_;
  uint64_t n;
  AMRG_RETURN_IF_ERROR(ReadVarintMax(max_length, what, &n));
  std::string_view bytes;
  Status s = ReadBytes(n, &bytes);
  if (!s.ok()) {
    pos_ = start;
    return s;
  }
  out->assign(bytes.data(), bytes.size());
  return Status::Ok();
}

}  // namespace amrg::internal

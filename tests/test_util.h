// Helpers shared by the tests: where the shared data lives, scratch
// directories, small files and fixture meshes.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <iterator>
#include <system_error>
#include <utility>
#include <vector>

#include "amrg/container.h"
#include "amrg/mesh.h"

namespace amrg::test {

// ../shared/data (AMRG_SHARED_DATA_DIR; the environment variable of the same
// name overrides it), or "" when it is absent: callers GTEST_SKIP.
inline std::string SharedDataDir() {
  std::string dir;
  if (const char* env = std::getenv("AMRG_SHARED_DATA_DIR")) dir = env;
#ifdef AMRG_SHARED_DATA_DIR
  if (dir.empty()) dir = AMRG_SHARED_DATA_DIR;
#endif
  std::error_code ec;
  if (dir.empty() || !std::filesystem::is_directory(dir, ec)) return "";
  return dir;
}

// SharedDataDir()/name, or "" when that sequence is absent.
inline std::string SharedSequenceDir(const std::string& name) {
  const std::string root = SharedDataDir();
  if (root.empty()) return "";
  const std::string dir = root + "/" + name;
  std::error_code ec;
  return std::filesystem::is_directory(dir, ec) ? dir : "";
}

// A fresh directory under $TMPDIR (or /tmp), removed with its contents when
// the object goes away.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/amrg_test_XXXXXX";
    if (::mkdtemp(tmpl.data()) == nullptr) {
      ADD_FAILURE() << "mkdtemp failed for " << tmpl;
    }
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

inline void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

inline std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// gzip (not zlib) encoding of `bytes`.
inline std::string GzipBytes(const std::string& bytes) {
  z_stream zs{};
  deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  std::string out(deflateBound(&zs, static_cast<uLong>(bytes.size())) + 32, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  zs.avail_in = static_cast<uInt>(bytes.size());
  zs.next_out = reinterpret_cast<Bytef*>(&out[0]);
  zs.avail_out = static_cast<uInt>(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

// Files in `dir` (names only, sorted), to check that nothing was left behind.
inline std::vector<std::string> ListNames(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Axis-aligned cube [0, s]^3 + offset, 8 vertices, 12 outward triangles.
inline Frame MakeCube(double s = 1.0, const Vec3& offset = Vec3::Zero()) {
  Frame f;
  for (int i = 0; i < 8; ++i) {
    f.positions.push_back(offset + s * Vec3((i & 1) ? 1 : 0, (i & 2) ? 1 : 0, (i & 4) ? 1 : 0));
  }
  f.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return f;
}

// Number of edges used by exactly one triangle, on the frame's own indices.
inline size_t CountBoundaryEdges(const Frame& f) {
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  for (const Triangle& t : f.triangles) {
    for (int c = 0; c < 3; ++c) {
      edges.emplace_back(std::min(t[c], t[(c + 1) % 3]), std::max(t[c], t[(c + 1) % 3]));
    }
  }
  std::sort(edges.begin(), edges.end());
  size_t boundary = 0;
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    boundary += (j - i == 1);
    i = j;
  }
  return boundary;
}

// The file without its frame index (FIDX): what a test that splices chunks
// in or out must do, since the index records every segment's offset (a
// file without one is valid: 1.0-1.2 files have none).
inline std::string WithoutFrameIndex(const std::string& bytes) {
  auto chunks = ListChunks(bytes);
  EXPECT_TRUE(chunks.ok()) << chunks.status().ToString();
  if (!chunks.ok()) return bytes;
  std::string out = bytes.substr(0, 12);
  for (const ChunkInfo& c : *chunks)
    if (c.type != "FIDX") out += bytes.substr(c.offset, 12 + uint64_t{c.length});
  return out;
}

// How many chunks of `type` the file holds (0 where it does not parse).
inline size_t CountChunks(const std::string& bytes, const std::string& type) {
  auto chunks = ListChunks(bytes);
  size_t n = 0;
  if (chunks.ok())
    for (const ChunkInfo& c : *chunks) n += c.type == type;
  return n;
}

// `bytes` with the payload of chunk `c` (one of ListChunks(bytes)) replaced
// by `payload`, its length and CRC rewritten. Use on a file without a frame
// index (WithoutFrameIndex): the index would no longer match.
inline std::string WithChunkPayload(const std::string& bytes, const ChunkInfo& c, const std::string& payload) {
  std::string chunk = bytes.substr(c.offset, 4);
  const uint32_t length = static_cast<uint32_t>(payload.size());
  for (int i = 0; i < 4; ++i) chunk.push_back(static_cast<char>((length >> (8 * i)) & 0xFF));
  chunk += payload;
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(chunk.data()), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()), length);
  for (int i = 0; i < 4; ++i) chunk.push_back(static_cast<char>((crc >> (8 * i)) & 0xFF));
  return bytes.substr(0, c.offset) + chunk + bytes.substr(c.offset + 12 + uint64_t{c.length});
}

}  // namespace amrg::test

// bench/hostile.sh's driver (docs/HOSTILE_INPUT.md "Bounded decoding").
//
//   hostile_forge forge OUT_DIR SEED.amrg...   writes forged copies of each seed (CRCs recomputed)
//   hostile_forge measure FILE...              decodes each file in a child process and prints
//                                              one JSON object per file: bytes, seconds, peak RSS
//
// Forged copies of each seed:
//  - per payload chunk (BMSH, CUVS, FMAT, GRPH, SKIN, TRCK, CORR, FIDX): the
//    int32 0x7fffffff written at evenly spread offsets (for BMSH, of the
//    Draco stream: the tex-coord orientation count is one of them);
//  - per BMSH: the prefix's vertex / triangle counts (and Draco's face count
//    with them) at and one past every limit: the format's, the default
//    budget's, and what the stream's size allows;
//  - per TRCK / CORR: the two counts their payload starts with (nodes or
//    vertices, frames) at and one past the format's item limit, and the
//    segment's own counts with one of them doubled.
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "amrg/codec.h"
#include "amrg/container.h"

namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

uint32_t GetU32(const std::string& b, size_t pos) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<uint8_t>(b[pos + i])) << (8 * i);
  return v;
}

void PutU32(std::string* b, size_t pos, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*b)[pos + i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

void PutVarint(std::string* out, uint64_t v) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7F) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

// Reads a varint at *pos (no checks beyond the end: the seeds are valid).
uint64_t GetVarint(const std::string& b, size_t* pos) {
  uint64_t v = 0;
  for (int shift = 0; *pos < b.size(); shift += 7) {
    const uint8_t c = static_cast<uint8_t>(b[(*pos)++]);
    v |= static_cast<uint64_t>(c & 0x7F) << shift;
    if (!(c & 0x80)) break;
  }
  return v;
}

// The file with chunk [offset, offset + 12 + length) replaced by `payload`, CRC recomputed.
std::string WithPayload(const std::string& file, size_t offset, const std::string& payload) {
  const uint32_t length = GetU32(file, offset + 4);
  std::string chunk = file.substr(offset, 8) + payload + "    ";
  PutU32(&chunk, 4, static_cast<uint32_t>(payload.size()));
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(chunk.data()), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()), static_cast<uInt>(payload.size()));
  PutU32(&chunk, chunk.size() - 4, static_cast<uint32_t>(crc));
  return file.substr(0, offset) + chunk + file.substr(offset + 12 + length);
}

// A BMSH payload with prefix counts (and, for edgebreaker / sequential, the
// Draco face count and the sequential point count) replaced.
std::string WithCounts(const std::string& payload, uint64_t vertices, uint64_t triangles) {
  size_t pos = 3;
  GetVarint(payload, &pos);
  GetVarint(payload, &pos);
  const uint64_t uvs = GetVarint(payload, &pos);
  std::string out = payload.substr(0, 3);
  PutVarint(&out, vertices);
  PutVarint(&out, triangles);
  PutVarint(&out, uvs);
  const std::string draco = payload.substr(pos);
  if (draco.size() < 12) return out + draco;
  const uint8_t method = static_cast<uint8_t>(draco[8]);
  size_t p = 11;
  if (method == 0) {  // sequential: faces, points
    GetVarint(draco, &p);
    GetVarint(draco, &p);
    out += draco.substr(0, 11);
    PutVarint(&out, triangles);
    PutVarint(&out, vertices);
  } else {  // edgebreaker: traverser, encoded vertices, faces
    ++p;
    const uint64_t encoded = GetVarint(draco, &p);
    GetVarint(draco, &p);
    out += draco.substr(0, 12);
    PutVarint(&out, encoded);
    PutVarint(&out, triangles);
  }
  return out + draco.substr(p);
}

int Forge(const std::string& dir, const std::vector<std::string>& seeds) {
  int n = 0;
  auto emit = [&](const std::string& bytes, const std::string& name) {
    std::ofstream(dir + "/" + name + ".amrg", std::ios::binary) << bytes;
    ++n;
  };
  const amrg::DecodeBudget budget;
  for (size_t s = 0; s < seeds.size(); ++s) {
    const std::string file = ReadAll(seeds[s]);
    auto chunks = amrg::ListChunks(file);
    if (!chunks.ok()) continue;
    int index = 0;
    for (const amrg::ChunkInfo& c : *chunks) {
      static const char* const kForged[] = {"BMSH", "CUVS", "FMAT", "GRPH", "SKIN", "TRCK", "CORR", "CORA", "CORS", "CORW",
                                            "PTCH", "PTCA", "FIDX"};
      if (std::find(std::begin(kForged), std::end(kForged), c.type) == std::end(kForged)) continue;
      const std::string payload = file.substr(c.offset + 8, GetU32(file, c.offset + 4));
      const std::string tag = "s" + std::to_string(s) + "_" + c.type + std::to_string(index++);
      // int32 max at spread offsets of the payload (at most 120 per chunk).
      const size_t step = payload.size() / 120 + 1;
      for (size_t at = c.type == "BMSH" ? 3 : 0; at + 4 <= payload.size(); at += step) {
        std::string forged = payload;
        PutU32(&forged, at, 0x7fffffffu);
        emit(WithPayload(file, c.offset, forged), tag + "_int32max_" + std::to_string(at));
      }
      if (c.type == "TRCK" || amrg::IsCorrectionsChunk(c.type)) {
        size_t pos = 0;
        // CORS, CORW: the subdivision levels come first; forged too (0, 3, large).
        const bool levelled = c.type == "CORS" || c.type == "CORW";
        const uint64_t levels = levelled ? GetVarint(payload, &pos) : 0;
        const std::string prefix = payload.substr(0, pos);
        if (levelled)
          for (uint64_t l : {uint64_t{0}, levels + 1, uint64_t{3}, uint64_t{1} << 40}) {
            std::string forged;
            PutVarint(&forged, l);
            emit(WithPayload(file, c.offset, forged + payload.substr(pos)), tag + "_levels_" + std::to_string(l));
          }
        const uint64_t items = GetVarint(payload, &pos), frames = GetVarint(payload, &pos);
        const std::string rest = payload.substr(pos);
        const uint64_t limit = c.type == "TRCK" ? amrg::ContainerLimits::kMaxNodeFrames
                                                : amrg::ContainerLimits::kMaxCorrectionVertexFrames;
        const std::pair<uint64_t, uint64_t> counts[] = {
            {items, limit / std::max<uint64_t>(items, 1)}, {items, limit / std::max<uint64_t>(items, 1) + 1},
            {limit / std::max<uint64_t>(frames, 1), frames}, {2 * items, frames}, {items, 2 * frames}};
        for (const auto& [a, b] : counts) {
          std::string forged = prefix;
          PutVarint(&forged, a);
          PutVarint(&forged, b);
          emit(WithPayload(file, c.offset, forged + rest),
               tag + "_counts_" + std::to_string(a) + "x" + std::to_string(b));
        }
      }
      if (c.type != "BMSH") continue;
      const uint64_t by_size = 64 * payload.size() + 4096;
      const std::pair<const char*, uint64_t> limits[] = {
          {"format", amrg::ContainerLimits::kMaxTriangles}, {"budget", budget.max_triangles}, {"size", by_size}};
      for (const auto& [name, limit] : limits) {
        for (uint64_t v : {limit, limit + 1}) {
          const std::string suffix = std::string(name) + "_" + std::to_string(v);
          emit(WithPayload(file, c.offset, WithCounts(payload, 3, v)), tag + "_triangles_" + suffix);
          emit(WithPayload(file, c.offset, WithCounts(payload, std::min<uint64_t>(v, amrg::ContainerLimits::kMaxVertices + 1), v)),
               tag + "_both_" + suffix);
        }
      }
    }
  }
  std::fprintf(stderr, "%d forged files in %s\n", n, dir.c_str());
  return 0;
}

// What amrg-decode does to a file, without writing frames.
void DecodeInProcess(const std::string& bytes) {
  auto sequence = amrg::ReadContainer(bytes);
  if (!sequence.ok() || !amrg::BindSegments(*sequence).ok()) return;
  for (uint32_t t = 0; t < sequence->frame_count; ++t) {
    (void)amrg::DecodeFrame(*sequence, t, amrg::ReconstructMethod::kSkin);
  }
}

int Measure(const std::vector<std::string>& files) {
  for (const std::string& path : files) {
    const std::string bytes = ReadAll(path);
    const auto start = std::chrono::steady_clock::now();
    const pid_t pid = fork();
    if (pid == 0) {
      DecodeInProcess(bytes);
      _exit(0);
    }
    int status = 0;
    struct rusage usage {};
    wait4(pid, &status, 0, &usage);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("{\"file\": \"%s\", \"bytes\": %zu, \"seconds\": %.4f, \"peak_rss_kb\": %ld, \"exit\": %d}\n",
                path.c_str(), bytes.size(), seconds, usage.ru_maxrss, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "forge" && argc >= 4) return Forge(argv[2], std::vector<std::string>(argv + 3, argv + argc));
  if (mode == "measure" && argc >= 3) return Measure(std::vector<std::string>(argv + 2, argv + argc));
  std::fprintf(stderr, "usage: hostile_forge forge OUT_DIR SEED.amrg... | measure FILE...\n");
  return 2;
}

// The body of the OBJ and PLY reader fuzz targets.
//
// The bytes are parsed from memory (ParseFrame) and, for one input in eight
// (by a hash of the bytes, so the choice is the same on every replay) and
// every input of the replay driver, from a file in a private temporary
// directory (ReadFrame), which must give the same result: the file's write,
// read and removal were a third of an execution, all of it in the kernel;
// where the reader skipped OpenMesh's importer (an oriented manifold, no
// vertex duplicated), the importer must agree that it splits nothing; a
// frame that was read is then cleaned. The directory holds nothing else,
// so mtllib / TextureFile names resolve to nothing unless they are absolute.
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "amrg/clean.h"
#include "amrg/io.h"
#include "frame_topology.h"
#include "fuzz_util.h"

namespace amrg::fuzz {

inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/amrg_fuzz_XXXXXX";
    AMRG_FUZZ_CHECK(::mkdtemp(tmpl.data()) != nullptr);
    return tmpl;
  }();
  return dir;
}

// Whether this input also goes through a file: always in the replay driver,
// else one in eight by the bytes' FNV-1a hash.
inline bool ReadsFromAFile(const uint8_t* data, size_t size) {
  static const bool replaying = std::getenv("AMRG_FUZZ_REPLAY") != nullptr;  // set by replay_main.cpp
  if (replaying) return true;
  uint32_t h = 2166136261u;
  for (size_t i = 0; i < size; ++i) h = (h ^ data[i]) * 16777619u;
  return (h & 7) == 0;
}

inline void FuzzMeshReader(const uint8_t* data, size_t size, const char* name) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::string path = ScratchDir() + "/" + name;

  ReadReport memory_report;
  StatusOr<Frame> parsed = ParseFrame(bytes, path, &memory_report);

  if (ReadsFromAFile(data, size)) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    AMRG_FUZZ_CHECK(f != nullptr);
    AMRG_FUZZ_CHECK(std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size());
    AMRG_FUZZ_CHECK(std::fclose(f) == 0);
    ReadReport file_report;
    StatusOr<Frame> read = ReadFrame(path, &file_report);
    std::remove(path.c_str());
    AMRG_FUZZ_CHECK(parsed.ok() == read.ok());
    if (parsed.ok()) {
      AMRG_FUZZ_CHECK(parsed->positions.size() == read->positions.size());
      AMRG_FUZZ_CHECK(parsed->triangles == read->triangles);
      AMRG_FUZZ_CHECK(parsed->triangle_materials == read->triangle_materials);
      AMRG_FUZZ_CHECK(memory_report.duplicated_vertices == file_report.duplicated_vertices);
    } else {
      AMRG_FUZZ_CHECK(parsed.status().code() == read.status().code());
    }
  }
  if (!parsed.ok()) {
    AMRG_FUZZ_CHECK(!parsed.status().message().empty());
    return;
  }
  CheckFrameInvariants(*parsed);
  if (memory_report.duplicated_vertices == 0 && IsOrientedManifold(parsed->positions.size(), parsed->triangles)) {
    std::vector<Triangle> triangles = parsed->triangles;
    StatusOr<std::vector<uint32_t>> split = SplitFacesThroughOpenMesh(parsed->positions.size(), triangles, path);
    AMRG_FUZZ_CHECK(split.ok() && split->empty());
  }

  StatusOr<CleanMesh> clean = CleanFrame(*parsed);
  if (!clean.ok()) return;
  const CleanMesh& c = *clean;
  AMRG_FUZZ_CHECK(c.frame_to_welded.size() == parsed->positions.size());
  AMRG_FUZZ_CHECK(c.triangle_to_frame.size() == c.triangles.size());
  AMRG_FUZZ_CHECK(c.component.size() == c.positions.size());
  for (const Triangle& t : c.triangles)
    for (uint32_t v : t) AMRG_FUZZ_CHECK(v < c.positions.size());
  for (uint32_t w : c.frame_to_welded) AMRG_FUZZ_CHECK(w == kInvalidIndex || w < c.positions.size());
  for (uint32_t id : c.component) AMRG_FUZZ_CHECK(id < c.component_area.size());
}

}  // namespace amrg::fuzz

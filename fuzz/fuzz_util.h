// Shared by the fuzz targets: a check that aborts (so libFuzzer and the
// replay driver report it as a crash, with the input saved), and invariants
// of the library's outputs.
#pragma once

#include <tbb/global_control.h>

#include <cstdio>
#include <cstdlib>

#include "amrg/mesh.h"

#define AMRG_FUZZ_CHECK(cond)                                                      \
  do {                                                                             \
    if (!(cond)) {                                                                 \
      std::fprintf(stderr, "%s:%d: fuzz check failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                \
    }                                                                              \
  } while (0)

// AMRG_FUZZ_CHECK(x.ok()) that prints x's message when it fails.
#define AMRG_FUZZ_CHECK_OK(x)                                                                  \
  do {                                                                                         \
    if (!(x).ok()) {                                                                           \
      std::fprintf(stderr, "%s:%d: fuzz check failed: %s: %s\n", __FILE__, __LINE__, #x,       \
                   (x).status().message().c_str());                                            \
      std::abort();                                                                            \
    }                                                                                          \
  } while (0)

namespace amrg::fuzz {

// One thread: fuzzers run one per core (fuzz/run.sh's 30-minute table runs
// two side by side), so TBB's workers would only compete with the process
// beside; and every result is the same for any thread count (tested), so
// nothing goes unexplored.
inline const tbb::global_control kOneThread(tbb::global_control::max_allowed_parallelism, 1);

// Every index of a frame the library hands out is in range, and the
// per-corner / per-vertex arrays have the sizes mesh.h promises.
inline void CheckFrameInvariants(const Frame& f) {
  const size_t nv = f.positions.size();
  for (const Triangle& t : f.triangles)
    for (uint32_t v : t) AMRG_FUZZ_CHECK(v < nv);
  AMRG_FUZZ_CHECK(f.uv_triangles.empty() || f.uv_triangles.size() == f.triangles.size());
  for (const Triangle& t : f.uv_triangles)
    for (uint32_t v : t) AMRG_FUZZ_CHECK(v < f.uvs.size());
  AMRG_FUZZ_CHECK(f.colors.empty() || f.colors.size() == nv);
  AMRG_FUZZ_CHECK(f.triangle_materials.empty() || f.triangle_materials.size() == f.triangles.size());
  for (uint32_t m : f.triangle_materials) AMRG_FUZZ_CHECK(m < f.materials.size());
}

}  // namespace amrg::fuzz

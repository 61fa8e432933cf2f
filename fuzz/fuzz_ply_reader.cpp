// Fuzz target: bytes of a PLY file (ascii or binary, plain or gzipped) →
// ParseFrame, ReadFrame on a temporary file, CleanFrame. See
// fuzz_mesh_reader.h.
#include "fuzz_mesh_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  amrg::fuzz::FuzzMeshReader(data, size, "fuzz.ply");
  return 0;
}

// Fuzz target: bytes of an OBJ file (plain or gzipped) → ParseFrame, the
// same bytes through ReadFrame on a temporary file (the two must agree), then
// CleanFrame of the frame. Must never crash or hang; every frame handed out
// must be consistent (indices in range).
#include "fuzz_mesh_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  amrg::fuzz::FuzzMeshReader(data, size, "fuzz.obj");
  return 0;
}

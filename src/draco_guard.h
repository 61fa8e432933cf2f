// Bounded decoding of the BMSH chunk's Draco stream (docs/FORMAT.md §BMSH,
// §Limits; docs/HOSTILE_INPUT.md "Base mesh: Draco").
//
// Draco 1.5.5 bounds neither time nor memory by its stream: its decoder
// allocates what the counts it reads say. Before Draco runs, amrg reads the
// stream's own header (magic, bitstream 2.2, mesh, method, flags, the face
// and point counts of the connectivity header) and checks every count
// against the BMSH prefix, the limits and the stream's length. While Draco
// runs, two hooks of a Draco decoder subclass check what only appears later:
// the attribute descriptors (before any attribute is created) and the
// tex-coord prediction's orientation count (before Draco resizes to it).
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>

#include <draco/mesh/mesh.h>

#include "amrg/container.h"
#include "amrg/status.h"

namespace amrg::internal {

// What the BMSH prefix declares and the decoder allows.
struct DracoExpectation {
  uint32_t vertex_count = 0;    // POSITION values
  uint32_t triangle_count = 0;  // faces
  bool uvs = false;             // a TEX_COORD attribute
  bool colors = false;          // a COLOR attribute
};

// Draco's methods, as written in its header. On-disk values: must not change.
enum class DracoMethod : uint8_t { kSequential = 0, kEdgebreaker = 1 };

// Counts read from the Draco header, checked.
struct DracoStreamHeader {
  DracoMethod method = DracoMethod::kEdgebreaker;
  uint32_t faces = 0;
  // Sequential: the point count (= the POSITION value count). Edgebreaker:
  // the encoded vertices + split symbols, an upper bound of the points
  // before the attribute seams split them (≤ 4 × faces).
  uint32_t points = 0;
};

// Largest triangle count a Draco stream of `bytes` bytes may declare
// (docs/FORMAT.md §Limits): kMaxTrianglesPerDracoByte × bytes + kMinTriangleAllowance.
constexpr uint64_t kMaxTrianglesPerDracoByte = 64;
constexpr uint64_t kMinTriangleAllowance = 4096;
uint64_t MaxDracoTriangles(uint64_t bytes);

// The counts of a BMSH prefix against `budget` (vertices, triangles, and the
// decode memory estimated for them, EstimateBaseMeshDecodeBytes or
// EstimateLayoutMeshDecodeBytes): ResourceExhausted naming the budget field.
Status CheckBaseMeshBudget(uint64_t vertices, uint64_t triangles, uint64_t estimated_bytes, const DecodeBudget& budget);

// Parses and checks the header of `draco` (the BMSH bytes after the prefix,
// which start at payload offset `offset`). Errors name the field, its
// payload offset and the limit it breaks.
StatusOr<DracoStreamHeader> CheckDracoHeader(std::string_view draco, uint64_t offset,
                                             const DracoExpectation& expect);

// Decodes a stream CheckDracoHeader accepted, with the in-decoder checks.
// Bit-identical to draco::Decoder::DecodeMeshFromBuffer on every stream it
// accepts.
StatusOr<std::unique_ptr<draco::Mesh>> DecodeDracoBounded(std::string_view draco, uint64_t offset,
                                                          const DracoStreamHeader& header,
                                                          const DracoExpectation& expect);

}  // namespace amrg::internal

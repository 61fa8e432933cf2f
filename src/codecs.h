// Internal: helpers shared between the part coders and the container.
#pragma once

#include <cstdint>
#include <string_view>

#include "amrg/status.h"

namespace amrg::internal {

// The canonical vertex count declared in a BMSH payload's prefix (no Draco
// decode).
StatusOr<uint32_t> BaseMeshVertexCount(std::string_view bmsh_payload);

}  // namespace amrg::internal

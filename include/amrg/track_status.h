// Per node-frame track status: written by tracking (stage 5), stored by the
// container (stage 7). Its own header so that tracking does not depend on
// the container.
#pragma once

#include <cstdint>

namespace amrg {

// On-disk values (docs/FORMAT.md, TRCK): must not change.
enum class TrackStatus : uint8_t {
  kMatched = 0,    // the node was matched in this frame
  kPredicted = 1,  // the node lost its match; position predicted (tracking stage)
};

}  // namespace amrg

// Library version and .amrg bitstream version: defined here and nowhere else.
//
// Version policy (docs/FORMAT.md §"Versions"):
// - kFormatMajor changes when a reader of the previous major could misread a
//   new file (a field changes meaning, a required chunk changes layout). A
//   reader rejects any major other than its own with StatusCode::kUnsupported.
// - kFormatMinor changes when something is added that an older reader may
//   ignore safely (a new optional chunk type, skipped by older readers), or
//   an alternative coding of a required chunk behind a flag bit that older
//   readers check and refuse with a clear error, never misread (1.4: the
//   own-layout BMSH; 1.5: its second coding). A reader accepts every minor
//   of its major.
// Each bump is recorded in docs/FORMAT.md §Versions, and gets its
// own golden files under tests/golden/v<major>.<minor>/.
#pragma once

#include <cstdint>

namespace amrg {

// Library (API) version; follows the CMake project version.
constexpr int kVersionMajor = 0;
constexpr int kVersionMinor = 1;
constexpr int kVersionPatch = 0;
constexpr const char* kVersionString = "0.1.0";

// .amrg bitstream version: the newest this library writes (and reads).
constexpr uint8_t kFormatMajor = 1;
constexpr uint8_t kFormatMinor = 9;

}  // namespace amrg

// Linked into every benchmark: the allocator settings of the tools
// (cli::KeepFreedMemory), so that a benchmark measures what a tool's
// process sees. Without them glibc's dynamic mmap threshold made timings
// depend on what an earlier iteration happened to free (the Reeb graph
// 3.6 or 8.2 ms on the same code).
#include "cli_common.h"

namespace {
[[maybe_unused]] const bool kToolAllocator = (amrg::cli::KeepFreedMemory(), true);
}  // namespace

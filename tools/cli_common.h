// Conventions shared by every amrg-* tool.
//
//  - stdout carries the summary only; diagnostics go to stderr.
//  - Failure: one line "error: <message>" on stderr and exit code
//      1  runtime failure (I/O error, internal error),
//      2  bad input data or arguments (missing/malformed file, bad value).
//    Usage errors found by CLI11 exit with CLI11's own codes (100 + n);
//    --help exits 0.
//  - -q (errors only) / -v, -vv (more detail) select the LogLevel.
//  - Outputs are never overwritten without --force (CheckOutputPath) and are
//    written atomically (amrg::WriteFileAtomic, WriteJsonFile).
//  - Progress ("frame i/T, frames/s, time left") only when stderr is a
//    terminal, so logs and pipes stay clean.
//
// Typical main:
//
//   int main(int argc, char** argv) {
//     CLI::App app{"amrg-foo: does foo"};
//     amrg::cli::CommonOptions common;
//     amrg::cli::AddCommonOptions(app, &common);
//     std::string in;
//     app.add_option("input", in, "input file")->required();
//     return amrg::cli::RunTool(argc, argv, app, [&]() -> amrg::Status {
//       AMRG_RETURN_IF_ERROR(amrg::cli::CheckOutputPath(out, common.force));
//       ...
//       return amrg::Status::Ok();
//     });
//   }
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstddef>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "amrg/container.h"
#include "amrg/gltf.h"
#include "amrg/status.h"

namespace amrg::cli {

enum class LogLevel { kError = 0, kWarning = 1, kInfo = 2, kDetail = 3, kVerbose = 4 };

// The process-wide level (set by RunTool from CommonOptions; default kInfo).
LogLevel GetLogLevel();
void SetLogLevel(LogLevel level);
// printf-style line on stderr when `level` <= the current level; a newline is
// added. Warnings get a "warning: " prefix.
void Log(LogLevel level, const char* format, ...) __attribute__((format(printf, 2, 3)));

struct CommonOptions {
  bool quiet = false;   // -q
  int verbose = 0;      // -v (repeatable)
  bool force = false;   // --force
  int threads = 0;      // --threads, 0 = all cores
  LogLevel level() const;
};

// Adds -q/--quiet, -v/--verbose, --force, --threads to `app`.
void AddCommonOptions(CLI::App& app, CommonOptions* options);

// Adds --max-vertices, --max-triangles, --max-frames, --max-memory-mb
// (DecodeBudget, whose defaults they show) to a tool that reads .amrg files.
void AddBudgetOptions(CLI::App& app, DecodeBudget* budget);

// Exit code for a failed Status: 2 for bad input (kInvalidArgument,
// kNotFound, kInvalidData, kUnsupported, kResourceExhausted), 1 otherwise.
int ExitCodeFor(const Status& status);

// Keeps freed memory in the heap (glibc's mmap and trim thresholds at
// 256 MB). Every frame's analysis frees buffers of the same sizes that the
// next one allocates again; glibc served those above 128 KB with mmap and
// returned them at free, so each frame faulted its pages in anew (a fifth of
// amrg-graph's time on a 20k-triangle frame). Kept, a freed buffer is
// reused as it is; the peak is the same, since what is kept was in use
// before (docs/PERFORMANCE.md). RunTool calls it; the benchmarks too
// (bench/tool_allocator.cpp), so that they measure what a tool sees.
void KeepFreedMemory();

// Maps `bytes` of heap in one call (madvise MADV_POPULATE_WRITE) and frees
// them into the heap, where KeepFreedMemory keeps them: a one-shot run's
// later allocations then reuse mapped pages instead of faulting each in on
// first touch (about 4 µs a fault on this VM, a tenth of amrg-graph on a
// 20k-triangle frame). No-op where the kernel lacks the call (before 5.14).
void PrefaultHeap(size_t bytes);

// Parses argv (CLI11 errors/--help handled as CLI11 does), applies the common
// options found in `app` (if AddCommonOptions was called), runs `body`,
// prints "error: ..." for a failed Status or an escaped exception, and
// returns the exit code for main.
int RunTool(int argc, char** argv, CLI::App& app, const std::function<Status()>& body);

// OK when `path` can be written: its directory exists and the file does not
// (or `force`). InvalidArgument "PATH exists (use --force to overwrite)"
// otherwise.
Status CheckOutputPath(const std::string& path, bool force);

// Parses "A:B" (decimal, 0 <= A <= B) of option `option`; InvalidArgument
// "OPTION TEXT: expected A:B with 0 <= A <= B" otherwise.
Status ParseFrameRange(const std::string& option, const std::string& text, uint32_t* first, uint32_t* last);

// Writes `j` (pretty-printed, trailing newline) atomically.
Status WriteJsonFile(const std::string& path, const nlohmann::json& j);

// Writes `glb` atomically to `path` and prints the export's one-line summary.
// --gltf-morph-error and --gltf-morph-targets (GltfOptions' morph fields).
void AddGltfOptions(CLI::App& app, GltfOptions* options);

Status WriteGltfAndReport(const std::string& path, const std::string& glb, const GltfReport& report,
                          double seconds);

// Wall-clock timer, started at construction.
class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  void Reset() { start_ = std::chrono::steady_clock::now(); }
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  double Millis() const { return Seconds() * 1000.0; }

 private:
  std::chrono::steady_clock::time_point start_;
};

bool StderrIsTerminal();

// "label 12/60, 8.3 frames/s, 6 s left" on one self-overwriting stderr line,
// at most 10 times a second; silent unless stderr is a terminal and the log
// level is at least kInfo. Finish() (or the destructor) ends the line.
class Progress {
 public:
  Progress(std::string label, size_t total, std::string unit = "frames");
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Update(size_t done);
  void Finish();
  bool enabled() const { return enabled_; }

 private:
  void Print(size_t done, bool final);

  std::string label_, unit_;
  size_t total_;
  bool enabled_;
  bool printed_ = false;
  Timer timer_;
  double last_print_ = -1.0;
};

}  // namespace amrg::cli

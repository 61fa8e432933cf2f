#include "cli_common.h"

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>

#include "amrg/io.h"

namespace amrg::cli {

namespace fs = std::filesystem;

namespace {
std::atomic<int> g_level{int(LogLevel::kInfo)};
}  // namespace

LogLevel GetLogLevel() { return LogLevel(g_level.load()); }
void SetLogLevel(LogLevel level) { g_level.store(int(level)); }

void Log(LogLevel level, const char* format, ...) {
  if (int(level) > g_level.load()) return;
  char buf[4096];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buf, sizeof(buf), format, args);
  va_end(args);
  std::fprintf(stderr, "%s%s\n", level == LogLevel::kWarning ? "warning: " : "", buf);
}

LogLevel CommonOptions::level() const {
  if (quiet) return LogLevel::kError;
  return LogLevel(std::min(int(LogLevel::kInfo) + verbose, int(LogLevel::kVerbose)));
}

namespace {
// Where AddCommonOptions put the options of the app being run (one app per process).
CommonOptions* g_common = nullptr;
}  // namespace

void AddCommonOptions(CLI::App& app, CommonOptions* options) {
  g_common = options;
  app.add_flag("-q,--quiet", options->quiet, "Errors only on stderr (no progress, notes or warnings); the result still goes to stdout");
  app.add_flag("-v,--verbose", options->verbose, "More detail on stderr (-vv: even more)");
  app.add_flag("--force", options->force, "Overwrite existing output files");
  app.add_option("--threads", options->threads, "Worker threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
}

void AddBudgetOptions(CLI::App& app, DecodeBudget* budget) {
  app.add_option("--max-vertices", budget->max_vertices, "refuse a base mesh of more vertices (decode budget)")
      ->capture_default_str();
  app.add_option("--max-triangles", budget->max_triangles, "refuse a base mesh of more triangles (decode budget)")
      ->capture_default_str();
  app.add_option("--max-frames", budget->max_frames, "refuse a sequence of more frames (decode budget)")
      ->capture_default_str();
  app.add_option_function<uint64_t>(
         "--max-memory-mb", [budget](uint64_t mb) { budget->max_memory_bytes = mb << 20; },
         "refuse a file whose decode is estimated to need more memory, in MiB (default " +
             std::to_string(budget->max_memory_bytes >> 20) + ")");
}

int ExitCodeFor(const Status& status) {
  switch (status.code()) {
    case StatusCode::kOk: return 0;
    case StatusCode::kInvalidArgument:
    case StatusCode::kNotFound:
    case StatusCode::kInvalidData:
    case StatusCode::kUnsupported:
    case StatusCode::kResourceExhausted: return 2;
    default: return 1;
  }
}

namespace {
// One line: newlines inside a message would break "error: <one line>".
std::string OneLine(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}
}  // namespace

void KeepFreedMemory() {
  constexpr int kKeep = 256 << 20;
  mallopt(M_MMAP_THRESHOLD, kKeep);
  mallopt(M_TRIM_THRESHOLD, kKeep);
  mallopt(M_TOP_PAD, 16 << 20);
}

void PrefaultHeap(size_t bytes) {
#ifdef MADV_POPULATE_WRITE
  const long page = sysconf(_SC_PAGESIZE);
  if (page <= 0 || bytes < 2 * static_cast<size_t>(page)) return;
  char* block = static_cast<char*>(std::malloc(bytes));
  if (block == nullptr) return;
  const uintptr_t first = (reinterpret_cast<uintptr_t>(block) + page - 1) / page * page;
  const uintptr_t last = (reinterpret_cast<uintptr_t>(block) + bytes) / page * page;
  if (last > first) (void)madvise(reinterpret_cast<void*>(first), last - first, MADV_POPULATE_WRITE);
  std::free(block);
#else
  (void)bytes;
#endif
}

int RunTool(int argc, char** argv, CLI::App& app, const std::function<Status()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (g_common) SetLogLevel(g_common->level());
  KeepFreedMemory();
  try {
    const Status status = body();
    if (status.ok()) return 0;
    std::fflush(stdout);
    std::fprintf(stderr, "error: %s\n", OneLine(status.ToString()).c_str());
    return ExitCodeFor(status);
  } catch (const std::bad_alloc&) {
    std::fflush(stdout);
    std::fprintf(stderr, "error: out of memory\n");
    return 1;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::fprintf(stderr, "error: internal: %s\n", OneLine(e.what()).c_str());
    return 1;
  }
}

Status CheckOutputPath(const std::string& path, bool force) {
  if (path.empty()) return InvalidArgument("empty output path");
  std::error_code ec;
  const fs::path p(path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!fs::is_directory(dir, ec)) return NotFound(path + ": directory " + dir.string() + " does not exist");
  if (fs::is_directory(p, ec)) return InvalidArgument(path + ": is a directory");
  if (fs::exists(p, ec) && !force) return InvalidArgument(path + " exists (use --force to overwrite)");
  return Status::Ok();
}

Status ParseFrameRange(const std::string& option, const std::string& text, uint32_t* first, uint32_t* last) {
  auto number = [](const std::string& digits, uint32_t* v) {
    if (digits.empty() || digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) return false;
    *v = static_cast<uint32_t>(std::stoul(digits));
    return true;
  };
  const size_t colon = text.find(':');
  uint32_t a = 0, b = 0;
  if (colon == std::string::npos || !number(text.substr(0, colon), &a) || !number(text.substr(colon + 1), &b) || a > b)
    return InvalidArgument(option + " " + text + ": expected A:B with 0 <= A <= B");
  *first = a, *last = b;
  return Status::Ok();
}

Status WriteJsonFile(const std::string& path, const nlohmann::json& j) {
  std::string text;
  try {
    text = j.dump(2);
  } catch (const std::exception& e) {
    return Internal(path + ": cannot serialise JSON (" + e.what() + ")");
  }
  text += '\n';
  return WriteFileAtomic(path, text);
}

bool StderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, size_t total, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      enabled_(StderrIsTerminal() && GetLogLevel() >= LogLevel::kInfo) {}

Progress::~Progress() { Finish(); }

void Progress::Update(size_t done) {
  if (!enabled_) return;
  const double t = timer_.Seconds();
  if (last_print_ >= 0 && t - last_print_ < 0.1 && done < total_) return;
  last_print_ = t;
  Print(done, false);
}

void Progress::Finish() {
  if (!enabled_ || !printed_) return;
  std::fprintf(stderr, "\n");
  printed_ = false;
  enabled_ = false;
}

void Progress::Print(size_t done, bool /*final*/) {
  const double t = timer_.Seconds();
  const double rate = t > 0 ? double(done) / t : 0.0;
  char left[32] = "";
  if (rate > 0 && done < total_) {
    std::snprintf(left, sizeof(left), ", %.0f s left", double(total_ - done) / rate);
  }
  std::fprintf(stderr, "\r%s %zu/%zu, %.1f %s/s%s\033[K", label_.c_str(), done, total_, rate, unit_.c_str(), left);
  std::fflush(stderr);
  printed_ = true;
}

void AddGltfOptions(CLI::App& app, GltfOptions* options) {
  app.add_option("--gltf-morph-error", options->morph_max_error_pct,
                 "glTF: the per-frame corrections become morph targets that keep every vertex within this % of the "
                 "diagonal of the corrected decode")
      ->check(CLI::Range(1e-6, 100.0))->capture_default_str();
  app.add_option("--gltf-morph-targets", options->max_morph_targets,
                 "glTF: at most this many morph targets per segment (0: the pose layer only)")
      ->check(CLI::Range(0, 4096))->capture_default_str();
}

Status WriteGltfAndReport(const std::string& path, const std::string& glb, const GltfReport& report,
                          double seconds) {
  AMRG_RETURN_IF_ERROR(WriteFileAtomic(path, glb));
  std::printf("glTF: %s, %.1f KB: %zu segment(s), %zu joints, %zu vertices (%zu seam copies), %zu triangles, "
              "%zu keyframes at %g fps%s, %.0f ms\n",
              path.c_str(), report.bytes / 1000.0, report.segments, report.joints, report.vertices,
              report.seam_copies, report.triangles, report.keyframes, report.fps,
              report.fps_assumed ? " (assumed: the sequence stores none)" : "", 1000.0 * seconds);
  if (report.texture_transcoded) Log(LogLevel::kInfo, "glTF: the texture was transcoded to JPEG");
  if (report.corrected_segments && report.morph_targets == 0)
    Log(LogLevel::kWarning,
        "glTF: carries the pose layer only (no morph targets): the per-frame corrections of %zu segment(s) are not "
        "in it; its vertices are up to %.3f %% of the diagonal from the corrected decode",
        report.corrected_segments, report.morph_max_error_pct);
  else if (report.morph_capped_segments)
    Log(LogLevel::kWarning,
        "glTF: the corrections of %zu segment(s) need more than --gltf-morph-targets morph targets for the "
        "tolerance; its vertices are up to %.3f %% of the diagonal from the corrected decode",
        report.morph_capped_segments, report.morph_max_error_pct);
  if (report.morph_targets && report.morph_blend_limited)
    Log(LogLevel::kWarning,
        "glTF: %zu vertex-frames lie between joints whose rotations nearly cancel: no morph target reaches the "
        "decode there (up to %.3f %% of the diagonal from it)",
        report.morph_blend_limited, report.morph_blend_error_pct);
  if (report.corrected_segments && report.morph_targets && !report.morph_capped_segments)
    Log(LogLevel::kInfo,
        "glTF: corrections of %zu segment(s) as %zu morph targets, every vertex within %.4f %% of the diagonal of "
        "the corrected decode",
        report.corrected_segments, report.morph_targets, report.morph_max_error_pct);
  if (report.patched_frames)
    Log(LogLevel::kWarning,
        "glTF: %zu frame(s) have local patches (PTCH) that one glTF mesh cannot switch frame by frame: they are "
        "exported without them, up to %.3f %% of the diagonal from the decoded frames (OBJ frames keep them)",
        report.patched_frames, report.patch_error_pct);
  if (report.static_vertices)
    Log(LogLevel::kInfo, "glTF: %zu vertices move with no node (bound to the segment root)", report.static_vertices);
  return Status::Ok();
}

}  // namespace amrg::cli

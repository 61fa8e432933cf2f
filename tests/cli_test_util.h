// Helpers of the tests that run the command-line tools (AMRG_TOOLS_DIR) on
// generated figures: run a tool with its output captured, quote arguments,
// write a figure's frames.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <initializer_list>
#include <ostream>
#include <string>
#include <vector>

#include "amrg/io.h"
#include "amrg/synth.h"
#include "test_util.h"

namespace amrg::test {

inline std::string Tool(const std::string& name) { return std::string(AMRG_TOOLS_DIR) + "/" + name; }

inline bool ToolsBuilt(std::initializer_list<const char*> names = {"amrg-encode", "amrg-decode"}) {
  for (const char* name : names)
    if (!std::filesystem::exists(Tool(name))) return false;
  return true;
}

#define SKIP_WITHOUT_TOOLS() \
  if (!ToolsBuilt()) GTEST_SKIP() << "amrg-encode / amrg-decode not built in " << AMRG_TOOLS_DIR

inline std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct RunResult {
  int exit_code = -1;  // the tool's exit code; 124 = timed out, >= 128 = killed by a signal
  std::string out, err;

  bool crashed() const { return exit_code >= 124 || exit_code < 0; }
  std::vector<std::string> err_lines() const {
    std::vector<std::string> lines;
    size_t start = 0;
    while (start < err.size()) {
      const size_t end = err.find('\n', start);
      lines.push_back(err.substr(start, end == std::string::npos ? std::string::npos : end - start));
      if (end == std::string::npos) break;
      start = end + 1;
    }
    return lines;
  }
  // Exactly one line on stderr, starting "error: ", ending in a newline.
  bool one_error_line() const {
    return err.rfind("error: ", 0) == 0 && std::count(err.begin(), err.end(), '\n') == 1 && err.back() == '\n';
  }
};

inline std::ostream& operator<<(std::ostream& os, const RunResult& r) {
  return os << "exit " << r.exit_code << ", stderr: " << r.err << ", stdout: " << r.out.substr(0, 500);
}

// Runs `tool args` under `timeout 20`, stdout and stderr captured in files
// of `scratch`.
inline RunResult RunCli(const std::string& tool, const std::string& args, const std::string& scratch) {
  const std::string out = scratch + "/stdout.txt", err = scratch + "/stderr.txt";
  const std::string cmd = "timeout 20 " + Quote(Tool(tool)) + " " + args + " > " + Quote(out) + " 2> " + Quote(err) +
                          " < /dev/null";
  const int rc = std::system(cmd.c_str());
  RunResult r;
  if (rc != -1 && WIFEXITED(rc)) r.exit_code = WEXITSTATUS(rc);
  else if (rc != -1 && WIFSIGNALED(rc)) r.exit_code = 128 + WTERMSIG(rc);
  r.out = ReadBytes(out);
  r.err = ReadBytes(err);
  std::remove(out.c_str());
  std::remove(err.c_str());
  return r;
}

// The walking figure of `options` as OBJ frames frame_0000.obj ... in `dir`.
// With options.texture, the textures and the MTL beside them.
inline void WriteFigureFrames(const std::string& dir, const SynthOptions& options) {
  auto generator = FigureGenerator::Create(options);
  ASSERT_TRUE(generator.ok()) << generator.status().ToString();
  std::filesystem::create_directories(dir);
  WriteOptions writer;
  ASSERT_TRUE(WriteFigureMaterials(*generator, dir, &writer).ok());
  for (int t = 0; t < options.frames; ++t) {
    auto frame = generator->MakeFrame(t);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%04d.obj", t);
    ASSERT_TRUE(WriteFrame(frame->frame, dir + name, writer).ok());
  }
}

// A small walking figure (about 2000 triangles), `frames` OBJ frames in `dir`.
inline void WriteFigureFrames(const std::string& dir, int frames, size_t triangles = 2000) {
  SynthOptions options;
  options.frames = frames;
  options.triangles = triangles;
  WriteFigureFrames(dir, options);
}

}  // namespace amrg::test

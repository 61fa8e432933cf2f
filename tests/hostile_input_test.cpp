// Hostile input through the command-line tools (docs/HOSTILE_INPUT.md).
//
//  - amrg-decode on a truncated or bit-flipped .amrg: a non-zero exit, exactly
//    one "error:" line on stderr naming what is wrong, no crash (a signal or
//    a sanitizer report), no hang (timeout 20 s), and no output left behind.
//  - amrg-encode on each class of bad input: the documented behaviour (a
//    clear error, or a repair that is reported), inputs never modified, and
//    nothing half-written after a failure.
//
// The tools are run from AMRG_TOOLS_DIR; the tests skip when they are not
// built.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/synth.h"
#include "cli_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

namespace fs = std::filesystem;
using test::ListNames;
using test::Quote;
using test::RunCli;
using test::RunResult;
using test::Tool;
using test::ToolsBuilt;
using test::WriteFigureFrames;
using test::ReadBytes;
using test::TempDir;
using test::WriteBytes;

// Bytes and modification time of every file under `dir`: inputs must come
// out of every run exactly as they went in.
struct Snapshot {
  std::map<std::string, std::pair<std::string, int64_t>> files;
  bool operator==(const Snapshot& o) const { return files == o.files; }
};
Snapshot Take(const std::string& dir) {
  Snapshot s;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    struct stat st {};
    ::stat(e.path().c_str(), &st);
    const int64_t mtime = int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
    s.files[e.path().string()] = {ReadBytes(e.path().string()), mtime};
  }
  return s;
}

// ---------------------------------------------------------------------------
// amrg-decode on damaged files
// ---------------------------------------------------------------------------

// A valid .amrg of a generated 4-frame, ~2000-triangle figure, and the frames
// amrg-decode writes for it (name → bytes).
class DamagedAmrg : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!ToolsBuilt()) GTEST_SKIP() << "tools not built in " << AMRG_TOOLS_DIR;
    WriteFigureFrames(dir_.File("frames"), 4);
    auto bytes = EncodeToBytes(dir_.File("frames"), EncoderOptions{});
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    valid_ = *bytes;
    WriteBytes(dir_.File("valid.amrg"), valid_);
    const RunResult r = RunCli("amrg-decode", Quote(dir_.File("valid.amrg")) + " -o " + Quote(dir_.File("reference")),
                            dir_.path());
    ASSERT_EQ(r.exit_code, 0) << r;
    for (const std::string& name : ListNames(dir_.File("reference")))
      reference_[name] = ReadBytes(dir_.File("reference/" + name));
    ASSERT_EQ(reference_.size(), 4u);
    auto chunks = ListChunks(valid_);
    ASSERT_TRUE(chunks.ok());
    chunks_ = *chunks;
  }

  // Decodes `bytes` into a fresh directory. On failure: one error line, no
  // crash, and no output directory (nor anything else) left behind. On success: the
  // frames are the reference frames, byte for byte (no silent garbage).
  // Returns the error line ("" on success).
  std::string DecodeDamaged(const std::string& bytes, const std::string& what) {
    const std::string in = dir_.File("damaged.amrg"), out = dir_.File("out");
    fs::remove_all(out);
    WriteBytes(in, bytes);
    const RunResult r = RunCli("amrg-decode", Quote(in) + " -o " + Quote(out), dir_.path());
    EXPECT_FALSE(r.crashed()) << what << ": " << r;
    if (r.exit_code == 0) {
      std::map<std::string, std::string> got;
      for (const std::string& name : ListNames(out)) got[name] = ReadBytes(out + "/" + name);
      EXPECT_TRUE(got == reference_) << what << ": decoded without an error but differs from the reference";
      return "";
    }
    EXPECT_TRUE(r.exit_code == 1 || r.exit_code == 2) << what << ": " << r;
    EXPECT_TRUE(r.one_error_line()) << what << ": " << r;
    EXPECT_TRUE(r.out.empty()) << what << ": " << r;
    EXPECT_FALSE(fs::exists(out)) << what << ": the output directory was left behind";
    EXPECT_EQ(ListNames(dir_.path()), (std::vector<std::string>{"damaged.amrg", "frames", "reference", "valid.amrg"}))
        << what << ": something was left next to the output";
    return r.err;
  }

  // The error names where: a chunk, an offset, or the part of the header.
  static bool NamesWhere(const std::string& e) {
    for (const char* word : {"chunk", "offset", "truncated", "magic", "version", "header"})
      if (e.find(word) != std::string::npos) return true;
    return false;
  }

  TempDir dir_;
  std::string valid_;
  std::map<std::string, std::string> reference_;
  std::vector<ChunkInfo> chunks_;
};

// Truncation through amrg-decode: the CLI's part (exit code, one error line,
// nothing left behind) is the same for every length, so a sample suffices:
// lengths inside the header, at and inside each chunk's framing (type,
// length, first payload byte, CRC), and 30 spread over the file, about 70 in
// all (a process each: about 1.5 s under ASan). Every length is read in
// process by Container.TruncationAtEveryLengthFailsCleanly.
TEST_F(DamagedAmrg, TruncatedFileFailsWithOneErrorLineAndLeavesNoFrames) {
  std::set<size_t> lengths = {0, 1, 4, 8, 11, 12};
  for (const ChunkInfo& c : chunks_) {
    const size_t end = c.offset + 8 + c.length + 4;
    for (size_t n : {c.offset, c.offset + 4, c.offset + 8, c.offset + 9, end - 4, end - 1}) lengths.insert(n);
  }
  for (size_t i = 0; i < 30; ++i) lengths.insert(valid_.size() * i / 30);
  size_t runs = 0;
  for (size_t n : lengths) {
    if (n >= valid_.size()) continue;
    const std::string e = DecodeDamaged(valid_.substr(0, n), "truncated to " + std::to_string(n) + " bytes");
    ASSERT_FALSE(e.empty()) << "a file truncated to " << n << " of " << valid_.size() << " bytes decoded";
    EXPECT_NE(e.find("truncated"), std::string::npos) << n << ": " << e;
    EXPECT_NE(e.find("damaged.amrg"), std::string::npos) << n << ": the error names the file: " << e;
    if (HasFailure()) break;
    ++runs;
  }
  std::cout << "[ truncation ] " << runs << " lengths of " << valid_.size() << " bytes, e.g.: "
            << DecodeDamaged(valid_.substr(0, valid_.size() / 2), "half");
}

// Bit-exact equality of two decoded frames (positions compared as doubles:
// a flipped bit that decodes must change nothing).
bool SameFrame(const Frame& a, const Frame& b) {
  auto same_points = [](const auto& x, const auto& y) {
    if (x.size() != y.size()) return false;
    for (size_t i = 0; i < x.size(); ++i)
      if (x[i] != y[i]) return false;
    return true;
  };
  return same_points(a.positions, b.positions) && a.triangles == b.triangles && same_points(a.uvs, b.uvs) &&
         a.uv_triangles == b.uv_triangles && a.colors == b.colors;
}

// The decoder's library path (what amrg-decode runs: ReadContainer,
// BindSegments, DecodeFrame for every frame). Returns the error ("" when
// every frame decoded) and the frames.
std::string DecodeInProcess(const std::string& bytes, std::vector<Frame>* frames) {
  frames->clear();
  auto sequence = ReadContainer(bytes);
  if (!sequence.ok()) return sequence.status().ToString();
  if (Status s = BindSegments(*sequence); !s.ok()) return s.ToString();
  for (uint32_t t = 0; t < sequence->frame_count; ++t) {
    auto frame = DecodeFrame(*sequence, t, ReconstructMethod::kSkin);
    if (!frame.ok()) return frame.status().ToString();
    frames->push_back(std::move(*frame));
  }
  return "";
}

// 1000 random single-bit flips through the library: each fails with an
// error or decodes to exactly the reference frames. In-process so that it
// stays fast under AddressSanitizer (a process per flip took > 600 s there).
TEST_F(DamagedAmrg, ThousandRandomBitFlipsFailOrDecodeIdenticallyInProcess) {
  std::vector<Frame> reference;
  ASSERT_EQ(DecodeInProcess(valid_, &reference), "");
  ASSERT_EQ(reference.size(), 4u);
  std::mt19937_64 rng(6);
  int errors = 0, identical = 0;
  std::vector<Frame> got;
  for (int i = 0; i < 1000; ++i) {
    std::string damaged = valid_;
    const size_t bit = rng() % (damaged.size() * 8);
    damaged[bit / 8] = static_cast<char>(damaged[bit / 8] ^ (1 << (bit % 8)));
    const std::string e = DecodeInProcess(damaged, &got);
    if (!e.empty()) {
      ++errors;
      EXPECT_TRUE(NamesWhere(e)) << "bit " << bit << ": " << e;
      continue;
    }
    ++identical;
    ASSERT_EQ(got.size(), reference.size()) << "bit " << bit;
    for (size_t t = 0; t < got.size(); ++t)
      ASSERT_TRUE(SameFrame(got[t], reference[t])) << "bit " << bit << " decoded without an error to other frame " << t;
  }
  std::cout << "[ bit flips, in process ] " << errors << " errors, " << identical << " identical decodes\n";
  EXPECT_GT(errors, 980);
}

// 40 random flips through amrg-decode (the CLI's part; the 1000 above are
// in process): one error line naming where, nothing left behind, or frames
// identical to the reference files.
TEST_F(DamagedAmrg, RandomBitFlipsFailWithOneErrorLineOrDecodeIdentically) {
  std::mt19937_64 rng(7);
  int errors = 0, identical = 0;
  std::map<std::string, int> kinds;  // first words of the messages
  for (int i = 0; i < 40; ++i) {
    std::string damaged = valid_;
    const size_t bit = rng() % (damaged.size() * 8);
    damaged[bit / 8] = static_cast<char>(damaged[bit / 8] ^ (1 << (bit % 8)));
    const std::string e = DecodeDamaged(damaged, "bit " + std::to_string(bit) + " flipped");
    if (e.empty()) {
      ++identical;
      continue;
    }
    ++errors;
    EXPECT_TRUE(NamesWhere(e)) << "bit " << bit << ": " << e;
    const size_t colon = e.find(": ", e.find("damaged.amrg"));
    ++kinds[e.substr(colon + 2, std::min<size_t>(24, e.find_first_of(":(", colon + 2) - colon - 2))];
    if (HasFailure()) break;
  }
  std::cout << "[ bit flips, amrg-decode ] " << errors << " errors, " << identical << " identical decodes;";
  for (const auto& [k, n] : kinds) std::cout << " '" << k << "' " << n;
  std::cout << "\n";
  EXPECT_GT(errors, 36);
}

TEST_F(DamagedAmrg, ExistingFrameIsRefusedBeforeAnythingIsWritten) {
  const std::string out = dir_.File("out");
  fs::create_directories(out);
  const std::string first = reference_.begin()->first, last = reference_.rbegin()->first;
  WriteBytes(out + "/" + last, "precious");
  const RunResult r = RunCli("amrg-decode", Quote(dir_.File("valid.amrg")) + " -o " + Quote(out), dir_.path());
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(r.one_error_line()) << r;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r;
  EXPECT_EQ(ListNames(out), std::vector<std::string>{last}) << "frames written before the refusal";
  EXPECT_EQ(ReadBytes(out + "/" + last), "precious");
  const RunResult forced =
      RunCli("amrg-decode", Quote(dir_.File("valid.amrg")) + " -o " + Quote(out) + " --force", dir_.path());
  EXPECT_EQ(forced.exit_code, 0) << forced;
  EXPECT_EQ(ReadBytes(out + "/" + last), reference_[last]);
  EXPECT_EQ(ReadBytes(out + "/" + first), reference_[first]);
}

// Runs `argv` in a child whose signal mask is empty and whose SIGINT and
// SIGTERM are at their defaults (as from a shell: the test process may
// block signals in its threads, and a child inherits the mask); stdout and
// stderr go to /dev/null. Returns the wait status.
// In a forked child: no signal blocked, SIGINT and SIGTERM at their defaults.
void ResetSignalsInChild() {
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}

int SpawnWithDefaultSignals(const std::vector<std::string>& argv) {
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ResetSignalsInChild();
    if (std::FILE* null = std::fopen("/dev/null", "w")) {
      ::dup2(::fileno(null), 1);
      ::dup2(::fileno(null), 2);
    }
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execvp(args[0], args.data());
    ::_exit(127);
  }
  int status = -1;
  if (pid > 0) ::waitpid(pid, &status, 0);
  return status;
}

// amrg-decode INPUT ARGS..., sent SIGINT after `delay` seconds (timeout -s
// INT); returns the wait status.
// Under the sanitizers, a SIGINT that lands while LeakSanitizer stops the
// world at exit can hang the process (its tracer loops; seen once in ~40
// runs here: 5 minutes, most of it system time; the google/sanitizers
// StopTheWorld hangs): these runs are about exit codes and files, so leak
// checking is off for them (every other CLI test keeps it), and a process
// still alive 60 s after the signal is killed (exit 137: the test fails, it
// does not stall).
int DecodeInterruptedAfter(const std::string& delay, const std::string& input, const std::vector<std::string>& args) {
  const char* asan = std::getenv("ASAN_OPTIONS");
  const std::string asan_options =
      std::string("ASAN_OPTIONS=") + (asan && *asan ? std::string(asan) + ":" : std::string()) + "detect_leaks=0";
  std::vector<std::string> argv = {"env", asan_options, "timeout", "--preserve-status", "-k", "60", "-s", "INT",
                                   delay, Tool("amrg-decode"), input};
  argv.insert(argv.end(), args.begin(), args.end());
  return SpawnWithDefaultSignals(argv);
}

std::string Seconds(int microseconds) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4f", microseconds / 1e6);
  return text;
}

// Ctrl-C at any moment: either the decode completed, or nothing is left
// (no frames, no staging directory, no output directory).
TEST_F(DamagedAmrg, InterruptAtAnyMomentLeavesAllFramesOrNothing) {
  const std::string out = dir_.File("out");
  int complete = 0, interrupted = 0;
  for (int us = 1000; us <= 120000; us += 3000) {
    fs::remove_all(out);
    const std::string delay = Seconds(us);
    const int rc = DecodeInterruptedAfter(delay, dir_.File("valid.amrg"), {"-o", out});
    ASSERT_TRUE(WIFEXITED(rc)) << delay;
    const int code = WEXITSTATUS(rc);
    if (code == 0) {
      ++complete;
      EXPECT_EQ(ListNames(out).size(), reference_.size()) << delay << " s";
    } else {
      ++interrupted;
      // 1: the handler saw it ("error: interrupted"); 130: before the handler.
      EXPECT_TRUE(code == 1 || code == 128 + SIGINT) << delay << " s: exit " << code;
      EXPECT_FALSE(fs::exists(out)) << delay << " s: exit " << code << ", left " << ListNames(out).size()
                                    << " entries";
    }
  }
  std::cout << "[ interrupt ] " << complete << " complete, " << interrupted << " interrupted\n";
  EXPECT_GT(interrupted, 0) << "no interrupt landed: the test does not test anything";
}

// WriteFileAtomic itself, with a write long enough (64 MB) for SIGINT to
// land inside it: a child process writes, the parent interrupts it after 0 to
// 60 ms. The whole file or none, never a temporary: without the signals held
// back, an interrupt inside the write leaves path.tmp.<pid>.<n>.
TEST(WriteFileAtomic, InterruptedWriteLeavesTheWholeFileOrNothing) {
  TempDir dir;
  const std::string path = dir.File("big.bin");
  const std::string bytes(64u << 20, 'x');
  int whole = 0, none = 0;
  for (int ms = 0; ms <= 60; ms += 4) {
    fs::remove(path);
    std::fflush(nullptr);
    const pid_t pid = ::fork();
    if (pid == 0) {
      ResetSignalsInChild();
      ::_exit(WriteFileAtomic(path, bytes).ok() ? 0 : 1);
    }
    ASSERT_GT(pid, 0);
    ::usleep(static_cast<useconds_t>(ms * 1000));
    ::kill(pid, SIGINT);
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_EQ(ListNames(dir.path()).size(), fs::exists(path) ? 1u : 0u) << ms << " ms: a temporary was left";
    if (fs::exists(path)) {
      EXPECT_EQ(fs::file_size(path), bytes.size()) << ms << " ms: a partial file";
      ++whole;
    } else {
      ++none;
    }
  }
  std::cout << "[ WriteFileAtomic interrupted ] " << whole << " whole, " << none << " none\n";
}

// A .glb whose header ("glTF", version, total length) matches its size.
bool IsWholeGlb(const std::string& path) {
  const std::string bytes = ReadBytes(path);
  if (bytes.size() < 12 || bytes.compare(0, 4, "glTF") != 0) return false;
  uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 8, 4);
  return length == bytes.size();
}

// amrg-decode --gltf alone (no staging directory: one WriteFileAtomic).
// Ctrl-C at any moment: the whole .glb (it loads) or no file at all, and no
// temporary next to it.
TEST_F(DamagedAmrg, InterruptDuringGltfExportLeavesTheWholeFileOrNothing) {
  const std::string glb = dir_.File("seq.glb");
  int complete = 0, interrupted = 0;
  for (int us = 1000; us <= 60000; us += 1500) {
    fs::remove(glb);
    const std::string delay = Seconds(us);
    const int rc = DecodeInterruptedAfter(delay, dir_.File("valid.amrg"), {"--gltf", glb});
    const int code = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
    for (const std::string& name : ListNames(dir_.path()))
      EXPECT_EQ(name.find(".tmp."), std::string::npos) << delay << " s: left " << name;
    if (code == 0) {
      ++complete;
      EXPECT_TRUE(IsWholeGlb(glb)) << delay << " s: a partial .glb";
    } else {
      ++interrupted;
      EXPECT_EQ(code, 128 + SIGINT) << delay;
      // Killed after the rename: the whole file. Before: none.
      if (fs::exists(glb)) {
        EXPECT_TRUE(IsWholeGlb(glb)) << delay << " s: a partial .glb after the interrupt";
      }
    }
  }
  std::cout << "[ interrupt --gltf ] " << complete << " complete, " << interrupted << " interrupted\n";
  EXPECT_GT(interrupted, 0) << "no interrupt landed: the test does not test anything";
}

// ---------------------------------------------------------------------------
// amrg-encode on bad input
// ---------------------------------------------------------------------------

// A scratch directory with frames/ (written by each test) and out/ (empty).
class BadEncoderInput : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!ToolsBuilt()) GTEST_SKIP() << "tools not built in " << AMRG_TOOLS_DIR;
    fs::create_directories(frames());
    fs::create_directories(out_dir());
  }
  std::string frames() const { return dir_.File("frames"); }
  std::string out_dir() const { return dir_.File("out"); }
  std::string output() const { return dir_.File("out/seq.amrg"); }

  // Runs amrg-encode FRAMES -o OUT [extra]; checks that the inputs are
  // unchanged, and on failure that one error line was printed and that
  // out/ holds nothing (no .amrg, no temporary).
  RunResult Encode(const std::string& extra = "", const std::string& in = "") {
    const std::string input = in.empty() ? frames() : in;
    const bool exists = fs::is_directory(input);
    Snapshot before;
    if (exists) before = Take(input);
    const std::vector<std::string> out_before = ListNames(out_dir());
    const RunResult r = RunCli("amrg-encode", Quote(input) + " -o " + Quote(output()) + " " + extra, dir_.path());
    EXPECT_FALSE(r.crashed()) << r;
    if (exists) {
      EXPECT_TRUE(Take(input) == before) << "amrg-encode modified its input";
    }
    if (r.exit_code != 0) {
      EXPECT_TRUE(r.one_error_line() || r.exit_code >= 100) << r;
      EXPECT_EQ(ListNames(out_dir()), out_before) << "a failed encode left something in out/";
    }
    return r;
  }

  // Decodes out/seq.amrg into decoded/ (exit 0 expected) and returns the frames.
  std::vector<Frame> Decode() {
    const std::string dec = dir_.File("decoded");
    fs::remove_all(dec);
    const RunResult r = RunCli("amrg-decode", Quote(output()) + " -o " + Quote(dec), dir_.path());
    EXPECT_EQ(r.exit_code, 0) << r;
    std::vector<Frame> frames;
    if (r.exit_code != 0) return frames;
    auto files = ListFrames(dec);
    EXPECT_TRUE(files.ok()) << files.status().ToString();
    if (!files.ok()) return frames;
    for (const std::string& f : *files) {
      auto frame = ReadFrame(f);
      EXPECT_TRUE(frame.ok()) << frame.status().ToString();
      if (frame.ok()) frames.push_back(std::move(frame).value());
    }
    return frames;
  }

  static bool AllFinite(const Frame& f) {
    for (const Vec3& p : f.positions)
      if (!p.allFinite()) return false;
    return true;
  }

  // Frame `t` of the figure as OBJ text (to edit).
  std::string FigureObj(int t, size_t triangles = 2000) {
    TempDir tmp;
    WriteFigureFrames(tmp.File("f"), t + 1, triangles);
    char name[64];
    std::snprintf(name, sizeof name, "/f/frame_%04d.obj", t);
    return ReadBytes(tmp.path() + name);
  }

  TempDir dir_;
};

TEST_F(BadEncoderInput, MissingDirectoryIsAUsageError) {
  const RunResult r = Encode("", dir_.File("no_such_dir"));
  EXPECT_EQ(r.exit_code, 105) << "CLI11's ExistingDirectory check (a ValidationError): " << r;
  EXPECT_NE(r.err.find("no_such_dir"), std::string::npos) << r;
  EXPECT_FALSE(fs::exists(output()));
}

TEST_F(BadEncoderInput, EmptyDirectoryIsInvalidData) {
  const RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("no mesh file"), std::string::npos) << r;
}

TEST_F(BadEncoderInput, OneFrameEncodesAndDecodes) {
  WriteFigureFrames(frames(), 1);
  const RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << r;
  const std::vector<Frame> decoded = Decode();
  ASSERT_EQ(decoded.size(), 1u);
  EXPECT_TRUE(AllFinite(decoded[0]));
}

TEST_F(BadEncoderInput, OtherFilesAreIgnoredButAMeshNamedFileThatIsNoMeshIsAnError) {
  WriteFigureFrames(frames(), 2);
  WriteBytes(frames() + "/notes.txt", "not a frame\n");
  WriteBytes(frames() + "/.hidden.obj", "garbage");
  RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << "other and hidden files are ignored: " << r;
  fs::remove(output());
  WriteBytes(frames() + "/frame_0001b.obj", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
  r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("frame_0001b.obj"), std::string::npos) << r;
}

TEST_F(BadEncoderInput, MixedObjAndPlyIsInvalidData) {
  WriteFigureFrames(frames(), 2);
  auto f = ReadFrame(frames() + "/frame_0001.obj");
  ASSERT_TRUE(f.ok());
  WriteOptions ply;
  ply.format = MeshFormat::kPly;
  ASSERT_TRUE(WriteFrame(*f, frames() + "/frame_0002.ply", ply).ok());
  const RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("mixes"), std::string::npos) << r;
}

TEST_F(BadEncoderInput, TruncatedObjIsInvalidDataNamingFileAndLine) {
  WriteFigureFrames(frames(), 3);
  const std::string path = frames() + "/frame_0001.obj";
  std::string text = ReadBytes(path);
  text.resize(text.size() - 7);  // inside the last face line
  WriteBytes(path, text);
  const RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("frame_0001.obj: line "), std::string::npos) << r;
}

TEST_F(BadEncoderInput, BinaryPlyWithAWrongElementCountIsInvalidData) {
  WriteFigureFrames(frames(), 2);
  WriteOptions ply;
  ply.format = MeshFormat::kPly;
  for (int t = 0; t < 2; ++t) {
    const std::string obj = frames() + "/frame_000" + std::to_string(t) + ".obj";
    auto f = ReadFrame(obj);
    ASSERT_TRUE(f.ok());
    ASSERT_TRUE(WriteFrame(*f, frames() + "/frame_000" + std::to_string(t) + ".ply", ply).ok());
    fs::remove(obj);
  }
  const std::string path = frames() + "/frame_0001.ply";
  std::string bytes = ReadBytes(path);
  const size_t at = bytes.find("element face ");
  ASSERT_NE(at, std::string::npos);
  const size_t end = bytes.find('\n', at);
  const long faces = std::stol(bytes.substr(at + 13, end - at - 13));
  bytes.replace(at, end - at, "element face " + std::to_string(faces + 5));
  WriteBytes(path, bytes);
  const RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("frame_0001.ply"), std::string::npos) << r;
}

// NaN and Inf vertices in a frame after the first: their faces are dropped
// from the analysed surface, the repair is reported, and the decoded frames
// are finite (they are the base frame moved by the tracks).
TEST_F(BadEncoderInput, NanAndInfCoordinatesAreRepairedAndReported) {
  WriteFigureFrames(frames(), 3);
  for (int t : {1, 2}) {
    const std::string path = frames() + "/frame_000" + std::to_string(t) + ".obj";
    auto f = ReadFrame(path);
    ASSERT_TRUE(f.ok());
    f->positions[10].x() = std::nan("");
    f->positions[20].y() = INFINITY;
    f->positions[30].z() = -INFINITY;
    ASSERT_TRUE(WriteFrame(*f, path, WriteOptions{}).ok());
  }
  const RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_NE(r.out.find("6 non-finite vertices"), std::string::npos) << r;
  const std::vector<Frame> decoded = Decode();
  ASSERT_EQ(decoded.size(), 3u);
  for (const Frame& f : decoded) EXPECT_TRUE(AllFinite(f)) << "non-finite positions decoded";
}

// The base frame (the first) becomes the decoded mesh, so a NaN there cannot
// be dropped silently: invalid data.
TEST_F(BadEncoderInput, NanInTheBaseFrameIsInvalidData) {
  WriteFigureFrames(frames(), 2);
  const std::string path = frames() + "/frame_0000.obj";
  auto f = ReadFrame(path);
  ASSERT_TRUE(f.ok());
  f->positions[10].x() = std::nan("");
  ASSERT_TRUE(WriteFrame(*f, path, WriteOptions{}).ok());
  const RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("not finite"), std::string::npos) << r;
}

// A figure 1e30 units tall: every stage works relative to the bounding box.
TEST_F(BadEncoderInput, CoordinatesOf1e30EncodeRelativeToTheBoundingBox) {
  WriteFigureFrames(frames(), 3);
  for (int t = 0; t < 3; ++t) {
    const std::string path = frames() + "/frame_000" + std::to_string(t) + ".obj";
    auto f = ReadFrame(path);
    ASSERT_TRUE(f.ok());
    for (Vec3& p : f->positions) p *= 1e30;
    ASSERT_TRUE(WriteFrame(*f, path, WriteOptions{}).ok());
  }
  const RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << r;
  const std::vector<Frame> decoded = Decode();
  ASSERT_EQ(decoded.size(), 3u);
  auto original = ReadFrame(frames() + "/frame_0002.obj");
  ASSERT_TRUE(original.ok());
  const double diag = BoundingBoxDiagonal(original->positions);
  EXPECT_GT(diag, 1e29);
  EXPECT_TRUE(AllFinite(decoded[2]));
  EXPECT_NEAR(BoundingBoxDiagonal(decoded[2].positions) / diag, 1.0, 0.05);
}

// One vertex far away (1e30) used by a face: a stated outcome, no crash and
// no non-finite output.
TEST_F(BadEncoderInput, OneVertexAt1e30IsEncodedOrRefusedCleanly) {
  WriteFigureFrames(frames(), 2);
  const std::string path = frames() + "/frame_0000.obj";
  std::string text = ReadBytes(path);
  auto f = ReadFrame(path);
  ASSERT_TRUE(f.ok());
  const size_t n = f->positions.size();
  text += "v 1e30 1e30 1e30\nf 1 2 " + std::to_string(n + 1) + "\n";
  WriteBytes(path, text);
  const RunResult r = Encode();
  std::cout << "[ outlier 1e30 ] " << r << "\n";
  if (r.exit_code == 0) {
    for (const Frame& d : Decode()) EXPECT_TRUE(AllFinite(d));
  } else {
    EXPECT_EQ(r.exit_code, 2) << r;
  }
}

TEST_F(BadEncoderInput, ZeroAreaAndDuplicateFacesAreDroppedAndReported) {
  WriteFigureFrames(frames(), 2);
  const std::string path = frames() + "/frame_0000.obj";
  std::string text = ReadBytes(path);
  // A zero-area face (three collinear vertices), a face naming a vertex
  // twice, and a duplicate of the first face.
  auto f = ReadFrame(path);
  ASSERT_TRUE(f.ok());
  const size_t n = f->positions.size();
  text += "v 0 0 0\nv 0.5 0 0\nv 1 0 0\nf " + std::to_string(n + 1) + " " + std::to_string(n + 2) + " " +
          std::to_string(n + 3) + "\nf 1 1 2\n";
  const Triangle& t0 = f->triangles[0];
  text += "f " + std::to_string(t0[0] + 1) + " " + std::to_string(t0[1] + 1) + " " + std::to_string(t0[2] + 1) + "\n";
  WriteBytes(path, text);
  const RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_NE(r.out.find("degenerate faces"), std::string::npos) << "the repair is reported: " << r;
  EXPECT_EQ(Decode().size(), 2u);
}

TEST_F(BadEncoderInput, NonManifoldEdgesAreRepairedAndReported) {
  WriteFigureFrames(frames(), 2);
  const std::string path = frames() + "/frame_0000.obj";
  std::string text = ReadBytes(path);
  auto f = ReadFrame(path);
  ASSERT_TRUE(f.ok());
  // A fin: a third face on the edge of face 0, to a new vertex.
  const Triangle& t0 = f->triangles[0];
  const Vec3 p = f->positions[t0[0]] + Vec3(0.01, 0.02, 0.03);
  text += "v " + std::to_string(p.x()) + " " + std::to_string(p.y()) + " " + std::to_string(p.z()) + "\n";
  text += "f " + std::to_string(t0[0] + 1) + " " + std::to_string(t0[1] + 1) + " " +
          std::to_string(f->positions.size() + 1) + "\n";
  WriteBytes(path, text);
  const RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_NE(r.out.find("duplicated (non-manifold) vertices"), std::string::npos) << r;
  EXPECT_EQ(Decode().size(), 2u);
}

// A second body (a box as large as the figure's torso) and a speck: both are
// kept in the mesh; the speck is a tiny component, left out of the graph.
TEST_F(BadEncoderInput, SeveralComponentsAreEncodedAndTinyOnesReported) {
  WriteFigureFrames(frames(), 2);
  for (int t = 0; t < 2; ++t) {
    const std::string path = frames() + "/frame_000" + std::to_string(t) + ".obj";
    auto f = ReadFrame(path);
    ASSERT_TRUE(f.ok());
    for (auto [size, offset] : {std::pair<double, Vec3>{0.4, Vec3(1.0, 0.5, 0)}, {0.002, Vec3(-1, 0, 0)}}) {
      const Frame cube = test::MakeCube(size, offset);
      const uint32_t base = static_cast<uint32_t>(f->positions.size());
      f->positions.insert(f->positions.end(), cube.positions.begin(), cube.positions.end());
      for (Triangle tri : cube.triangles) f->triangles.push_back({tri[0] + base, tri[1] + base, tri[2] + base});
    }
    ASSERT_TRUE(WriteFrame(*f, path, WriteOptions{}).ok());
  }
  const RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_NE(r.out.find("tiny components"), std::string::npos) << r;
  const std::vector<Frame> decoded = Decode();
  ASSERT_EQ(decoded.size(), 2u);
  auto original = ReadFrame(frames() + "/frame_0001.obj");
  ASSERT_TRUE(original.ok());
  EXPECT_EQ(decoded[1].triangle_count(), original->triangle_count()) << "components are kept";
}

TEST_F(BadEncoderInput, FrameWithNoFacesIsInvalidData) {
  WriteFigureFrames(frames(), 3);
  const std::string path = frames() + "/frame_0002.obj";
  std::string text = ReadBytes(path);
  text = text.substr(0, text.find("\nf ") + 1);
  WriteBytes(path, text);
  const RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("frame_0002.obj"), std::string::npos) << r;
  EXPECT_NE(r.err.find("no faces"), std::string::npos) << r;
}

// The MTL names a texture image that does not exist, or that is no image:
// bad input, naming the image (the texture would be lost otherwise). A
// missing MTL means no texture.
TEST_F(BadEncoderInput, MissingOrUnreadableTextureIsAnErrorAndMissingMtlMeansNoTexture) {
  WriteFigureFrames(frames(), 2);
  for (int t = 0; t < 2; ++t) {
    const std::string path = frames() + "/frame_000" + std::to_string(t) + ".obj";
    WriteBytes(path, "mtllib figure.mtl\nusemtl skin\n" + ReadBytes(path));
  }
  RunResult r = Encode();
  ASSERT_EQ(r.exit_code, 0) << "no MTL: encoded without a texture: " << r;
  fs::remove(output());
  WriteBytes(frames() + "/figure.mtl", "newmtl skin\nmap_Kd skin_texture.png\n");
  r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("skin_texture.png"), std::string::npos) << r;
  WriteBytes(frames() + "/skin_texture.png", "this is not a PNG");
  r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("skin_texture.png"), std::string::npos) << r;
  fs::remove(frames() + "/skin_texture.png");
  fs::create_directories(frames() + "/skin_texture.png");  // a directory by that name
  r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("skin_texture.png"), std::string::npos) << r;
}

TEST_F(BadEncoderInput, ExistingOutputIsRefusedWithoutForce) {
  WriteFigureFrames(frames(), 2);
  WriteBytes(output(), "precious");
  RunResult r = Encode();
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r;
  EXPECT_EQ(ReadBytes(output()), "precious");
  r = Encode("--force");
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_NE(ReadBytes(output()), "precious");
  EXPECT_EQ(ListNames(out_dir()), std::vector<std::string>{"seq.amrg"});
}

// An output path under a regular file cannot be created (whatever the user:
// chmod does not stop root, a file as directory does).
TEST_F(BadEncoderInput, OutputDirectoryThatCannotBeWrittenIsAnError) {
  WriteFigureFrames(frames(), 2);
  WriteBytes(dir_.File("somefile"), "x");
  const std::string bad = dir_.File("somefile/seq.amrg");
  const RunResult r = RunCli("amrg-encode", Quote(frames()) + " -o " + Quote(bad), dir_.path());
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(r.one_error_line()) << r;
  EXPECT_NE(r.err.find("somefile"), std::string::npos) << r;
  EXPECT_EQ(ReadBytes(dir_.File("somefile")), "x");
  // A report path that cannot be written is refused before any work.
  const RunResult rep = Encode("--report " + Quote(bad));
  EXPECT_EQ(rep.exit_code, 2) << rep;
  EXPECT_FALSE(fs::exists(output())) << "refused before encoding";
}

// ---------------------------------------------------------------------------
// Regressions found by fuzzing (their inputs are in fuzz/corpus/ too)
// ---------------------------------------------------------------------------

// The gzip trailer's size field is only a guess for the output buffer: a
// forged one (0xFFFFFFF0 on a 50-byte file) once reserved 1 GiB. Run in a
// child with 256 MiB of address space to spare: the read fails cleanly
// (the trailer does not match) instead of throwing bad_alloc.
TEST(HostileMeshFile, ForgedGzipSizeReservesNoMemory) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "address-space limits do not work under AddressSanitizer";
#else
  std::string gz = test::GzipBytes("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  for (int i = 0; i < 4; ++i) gz[gz.size() - 4 + i] = static_cast<char>(i == 0 ? 0xF0 : 0xFF);
  std::fflush(nullptr);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    long pages = 0;
    if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
      if (std::fscanf(f, "%ld", &pages) != 1) pages = 0;
      std::fclose(f);
    }
    const rlim_t limit = static_cast<rlim_t>(pages) * ::sysconf(_SC_PAGESIZE) + (rlim_t(256) << 20);
    const struct rlimit rl = {limit, limit};
    if (pages == 0 || ::setrlimit(RLIMIT_AS, &rl) != 0) ::_exit(4);
    try {
      StatusOr<Frame> f = ParseFrame(gz, "forged.obj");
      ::_exit(!f.ok() && f.status().code() == StatusCode::kInvalidData ? 0 : 2);
    } catch (...) {
      ::_exit(3);  // bad_alloc: the reserve was not capped
    }
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "3 = bad_alloc, 2 = not an InvalidData error, 4 = setup";
#endif
}


// A colour whose red is declared uchar but whose blue is float (the type of
// red decides the conversion) with a NaN blue, and a float vertex_indices
// list holding NaN or 1e300, once were undefined conversions (UBSan,
// fuzz_ply_reader). Now: colour 0, and InvalidData naming the item.
TEST(HostileMeshFile, PlyNanInMixedColourAndFloatIndicesIsHandled) {
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty float blue\n"
      "element face 1\nproperty list uchar float vertex_indices\nend_header\n";
  const std::string vertices = "0 0 0 1 2 nan\n1 0 0 1 2 300\n0 1 0 1 2 -inf\n";
  StatusOr<Frame> f = ParseFrame(header + vertices + "3 0 1 2\n", "nan_colour.ply");
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->colors.size(), 3u);
  EXPECT_TRUE((f->colors[0] == Rgb8{1, 2, 0}));
  EXPECT_TRUE((f->colors[1] == Rgb8{1, 2, 255}));
  EXPECT_TRUE((f->colors[2] == Rgb8{1, 2, 0}));
  for (const char* face : {"3 0 nan 2\n", "3 0 1e300 2\n", "3 0 -1e300 2\n", "3 0 1.5 2\n"}) {
    StatusOr<Frame> bad = ParseFrame(header + vertices + face, "bad_face.ply");
    ASSERT_FALSE(bad.ok()) << face;
    EXPECT_EQ(bad.status().code(), StatusCode::kInvalidData) << face;
    EXPECT_NE(bad.status().message().find("bad_face.ply: element 'face' item 0"), std::string::npos)
        << bad.status().message();
  }
}

}  // namespace
}  // namespace amrg

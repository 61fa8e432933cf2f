// amrg-decode IN.amrg -o OUT_DIR [--format obj|ply] [--frames A:B] [--method skin|paper] [--pose-only] [--force]
// amrg-decode IN.amrg --gltf OUT.glb [--force]            (either, or both)
//
// Writes one mesh per frame, named like the input frames: OBJ + one shared MTL
// (one material per input material, usemtl groups in the OBJ) + every
// texture, or PLY (with colour when the base mesh has it). --gltf
// writes the whole sequence as one skinned, animated glTF 2.0 binary
// (docs/GLTF.md), written atomically. Frames alone are decoded one segment
// at a time through the file's frame index (SequenceFile): --frames A:B reads
// only the segments that hold them, and memory does not grow with the file.
//
// Nothing half-written: every output path is checked before any work, the
// files are written into a staging directory OUT_DIR/.amrg-decode.<pid>/ and
// renamed into OUT_DIR only once every frame has decoded and been written. A
// failure, or SIGINT/SIGTERM while writing, removes the staging directory
// (and OUT_DIR if this run created it), so OUT_DIR never holds part of a
// decode.
#include <unistd.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "amrg/codec.h"
#include "amrg/gltf.h"
#include "amrg/sequence_file.h"
#include "amrg/io.h"
#include "amrg/materials.h"
#include "cli_common.h"

namespace fs = std::filesystem;

namespace {

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void OnSignal(int) { g_interrupted = 1; }

// Removes the staging directory (and the output directory when this run
// created it and it is still empty) unless Commit() was called.
class Staging {
 public:
  Staging(fs::path output, fs::path staging, bool created_output)
      : output_(std::move(output)), staging_(std::move(staging)), created_output_(created_output) {}
  ~Staging() {
    std::error_code ec;
    fs::remove_all(staging_, ec);
    if (!committed_ && created_output_) fs::remove(output_, ec);  // only if empty
  }
  void Commit() { committed_ = true; }

 private:
  fs::path output_, staging_;
  bool created_output_;
  bool committed_ = false;
};

}  // namespace

int main(int argc, char** argv) {
  using namespace amrg;
  CLI::App app{"amrg-decode: decode a .amrg file into one mesh per frame"};
  cli::CommonOptions common;
  cli::AddCommonOptions(app, &common);
  std::string input, output, gltf, range, format = "obj", method_name = "skin";
  app.add_option("IN", input, ".amrg file")->required()->check(CLI::ExistingFile);
  app.add_option("-o,--output", output, "output directory (created)");
  app.add_option("--gltf", gltf, "also (or only) write the sequence as one animated, skinned .glb");
  app.add_option("--format", format, "obj or ply")->check(CLI::IsMember({"obj", "ply"}))->capture_default_str();
  app.add_option("--frames", range, "frame range A:B (inclusive, 0-based)");
  bool pose_only = false;
  app.add_flag("--pose-only", pose_only, "decode the pose layer alone (skip the per-frame corrections)");
  GltfOptions gltf_options;
  cli::AddGltfOptions(app, &gltf_options);
  app.add_option("--method", method_name, "skin (default, crack-free) or paper (the paper's 4.2 baseline)")
      ->check(CLI::IsMember({"skin", "paper"}))->capture_default_str();

  DecodeBudget budget;
  cli::AddBudgetOptions(app, &budget);

  return cli::RunTool(argc, argv, app, [&]() -> Status {
    if (output.empty() && gltf.empty()) return InvalidArgument("nothing to write: give -o OUT_DIR and/or --gltf OUT.glb");
    if (!gltf.empty()) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(gltf, common.force));
    if (!gltf.empty() && !range.empty())
      return InvalidArgument("--frames applies to -o only: the .glb holds the whole sequence");
    // The .glb needs the whole sequence in memory. Frames alone are decoded
    // one segment at a time, reading only the segments --frames needs.
    std::optional<EncodedSequence> whole;
    std::unique_ptr<SequenceFile> file;
    if (!gltf.empty()) {
      AMRG_ASSIGN_OR_RETURN(std::string bytes, ReadFileMaybeGzip(input, budget.max_memory_bytes));
      auto sequence = ReadContainer(bytes, budget);
      if (!sequence.ok()) return Status(sequence.status().code(), input + ": " + sequence.status().message());
      AMRG_RETURN_IF_ERROR(BindSegments(*sequence));
      whole = std::move(sequence).value();
    } else {
      AMRG_ASSIGN_OR_RETURN(file, SequenceFile::Open(input, budget));
    }
    const EncodedSequence& seq = whole ? *whole : file->sequence();
    // The .glb, written atomically: alone, or after the frames have been committed.
    auto write_gltf = [&]() -> Status {
      cli::Timer gltf_timer;
      if (pose_only) gltf_options.max_morph_targets = 0;  // the same layer as the frames
      GltfReport report;
      AMRG_ASSIGN_OR_RETURN(std::string glb, ExportGltf(*whole, gltf_options, &report));
      return cli::WriteGltfAndReport(gltf, glb, report, gltf_timer.Seconds());
    };
    if (output.empty()) return write_gltf();
    uint32_t first = 0, last = seq.frame_count ? seq.frame_count - 1 : 0;
    if (!range.empty()) {
      AMRG_RETURN_IF_ERROR(cli::ParseFrameRange("--frames", range, &first, &last));
      if (last >= seq.frame_count)
        return InvalidArgument("--frames " + range + ": expected A:B with 0 <= A <= B < " + std::to_string(seq.frame_count));
    }
    if (fs::exists(output) && !fs::is_directory(output)) return InvalidArgument(output + " exists and is not a directory");

    const ReconstructMethod method = method_name == "paper" ? ReconstructMethod::kPaper : ReconstructMethod::kSkin;
    WriteOptions wo;
    wo.format = format == "ply" ? MeshFormat::kPly : MeshFormat::kObj;
    // Every name to write, checked before anything is.
    // OBJ: the MTL (one material, or every material of a multi-material
    // sequence) and every texture it names.
    const std::vector<Material> materials = SequenceMaterials(seq);
    const bool with_mtl = wo.format == MeshFormat::kObj && (seq.texture.has_value() || !materials.empty());
    std::vector<const EncodedTexture*> textures;
    if (wo.format == MeshFormat::kObj) {
      if (seq.texture) textures.push_back(&*seq.texture);
      for (const EncodedTexture& t : seq.extra_textures) textures.push_back(&t);
    }
    if (wo.format == MeshFormat::kPly && !materials.empty())
      cli::Log(cli::LogLevel::kWarning, "PLY has no materials: the %zu materials and their textures are not written "
               "(--format obj keeps them)", materials.size());
    std::vector<std::string> names;
    for (const EncodedTexture* t : textures) names.push_back(t->file_name);
    if (with_mtl) names.push_back("material.mtl");
    for (uint32_t t = first; t <= last; ++t) {
      const std::string stem = t < seq.frame_names.size() ? seq.frame_names[t] : "frame_" + std::to_string(t);
      names.push_back(stem + (wo.format == MeshFormat::kPly ? ".ply" : ".obj"));
    }
    std::set<std::string> unique;
    for (const std::string& name : names) {
      if (!unique.insert(name).second) return InvalidData(input + ": two outputs are named " + name);
      const std::string path = (fs::path(output) / name).string();
      if (fs::exists(path) && !common.force) return InvalidArgument(path + " exists (use --force to overwrite)");
      if (fs::is_directory(path)) return InvalidArgument(path + ": is a directory");
    }

    // From here on SIGINT/SIGTERM only set a flag, checked between frames,
    // so that the staging directory is always cleaned up.
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    std::error_code ec;
    const bool created = !fs::exists(output);
    fs::create_directories(output, ec);
    if (ec) return IoError("cannot create " + output + ": " + ec.message());
    const fs::path staging = fs::path(output) / (".amrg-decode." + std::to_string(::getpid()));
    fs::create_directory(staging, ec);
    if (ec) return IoError("cannot create " + staging.string() + ": " + ec.message());
    Staging guard(output, staging, created);
    auto staged = [&](const std::string& name) { return (staging / name).string(); };

    size_t next = 0;
    for (const EncodedTexture* t : textures) AMRG_RETURN_IF_ERROR(WriteFileAtomic(staged(names[next++]), t->bytes));
    if (with_mtl) {
      AMRG_RETURN_IF_ERROR(materials.empty() ? WriteMtl(staged(names[next++]), wo.material_name, seq.texture->file_name)
                                             : WriteMtl(staged(names[next++]), materials));
      wo.mtl_file_name = "material.mtl";
    }
    cli::Progress progress("decode", last - first + 1);
    cli::Timer timer;
    // From a file: the segment that holds frame t, alone in `current`.
    // Materials name their textures; the frames need the names, not the bytes.
    EncodedSequence current;
    current.frame_count = seq.frame_count;
    current.materials = seq.materials;
    auto texture_name = [](const EncodedTexture& t) { return EncodedTexture{t.file_name, t.media_type, {}}; };
    if (seq.texture) current.texture = texture_name(*seq.texture);
    for (const EncodedTexture& t : seq.extra_textures) current.extra_textures.push_back(texture_name(t));
    bool corrected = false;
    auto sequence_holding = [&](uint32_t t) -> StatusOr<const EncodedSequence*> {
      if (whole) return &*whole;
      const uint32_t k = file->SegmentOfFrame(t);
      if (current.segments.empty() || current.segments[0].first_frame != file->segments()[k].first_frame) {
        current.segments.clear();  // before the next one is read: one segment in memory
#ifdef __GLIBC__
        // Segments of different base meshes leave the heap fragmented; glibc
        // keeps what they freed (its mmap threshold rises after the first
        // large free) and the peak grows with the number of segments.
        malloc_trim(0);
#endif
        AMRG_ASSIGN_OR_RETURN(EncodedSegment segment, file->ReadSegment(k));
        AMRG_RETURN_IF_ERROR(BindSegment(segment));
        current.segments.push_back(std::move(segment));
      }
      return &current;
    };
    for (uint32_t t = first; t <= last; ++t) {
      if (g_interrupted) return IoError("interrupted: nothing written to " + output);
      AMRG_ASSIGN_OR_RETURN(const EncodedSequence* holding, sequence_holding(t));
      for (const EncodedSegment& s : holding->segments)
        if (t >= s.first_frame && t < s.first_frame + s.frame_count) corrected |= s.corrections.has_value();
      AMRG_ASSIGN_OR_RETURN(Frame frame, DecodeFrame(*holding, t, method, pose_only));
      AMRG_RETURN_IF_ERROR(WriteFrame(frame, staged(names[next++]), wo));
      progress.Update(t - first + 1);
    }
    if (g_interrupted) return IoError("interrupted: nothing written to " + output);
    for (const std::string& name : names) {
      fs::rename(staging / name, fs::path(output) / name, ec);
      if (ec) return IoError("cannot move " + name + " into " + output + ": " + ec.message());
    }
    guard.Commit();
    progress.Finish();
    const char* layers = !corrected ? "" : (pose_only || method == ReconstructMethod::kPaper ? ", pose layer only" : ", corrections applied");
    std::printf("%s: wrote frames %u..%u (%u) to %s as %s, method %s%s, %.1f ms/frame\n", input.c_str(), first, last,
                last - first + 1, output.c_str(), format.c_str(), method_name.c_str(), layers,
                1000.0 * timer.Seconds() / (last - first + 1));
    return gltf.empty() ? Status::Ok() : write_gltf();
  });
}

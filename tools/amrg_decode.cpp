// amrg-decode IN.amrg -o OUT_DIR [--format obj|ply] [--frames A:B] [--method skin|paper] [--force]
//
// Writes one mesh per frame, named like the input frames: OBJ + one shared MTL
// + the texture, or PLY (with colour when the base mesh has it).
#include <cstdio>
#include <filesystem>
#include <map>

#include "amrg/codec.h"
#include "amrg/io.h"
#include "cli_common.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  using namespace amrg;
  CLI::App app{"amrg-decode: decode a .amrg file into one mesh per frame"};
  cli::CommonOptions common;
  cli::AddCommonOptions(app, &common);
  std::string input, output, range, format = "obj", method_name = "skin";
  app.add_option("IN", input, ".amrg file")->required()->check(CLI::ExistingFile);
  app.add_option("-o,--output", output, "output directory (created)")->required();
  app.add_option("--format", format, "obj or ply")->check(CLI::IsMember({"obj", "ply"}))->capture_default_str();
  app.add_option("--frames", range, "frame range A:B (inclusive, 0-based)");
  app.add_option("--method", method_name, "skin (default, crack-free) or paper (the paper's 4.2 baseline)")
      ->check(CLI::IsMember({"skin", "paper"}))->capture_default_str();

  return cli::RunTool(argc, argv, app, [&]() -> Status {
    AMRG_ASSIGN_OR_RETURN(std::string bytes, ReadFileMaybeGzip(input));
    auto sequence = ReadContainer(bytes);
    if (!sequence.ok()) return Status(sequence.status().code(), input + ": " + sequence.status().message());
    AMRG_RETURN_IF_ERROR(BindSegments(*sequence));
    const EncodedSequence& seq = *sequence;
    uint32_t first = 0, last = seq.frame_count ? seq.frame_count - 1 : 0;
    if (!range.empty()) {
      unsigned a = 0, b = 0;
      char extra = 0;
      if (std::sscanf(range.c_str(), "%u:%u%c", &a, &b, &extra) != 2 || a > b || b >= seq.frame_count)
        return InvalidArgument("--frames " + range + ": expected A:B with 0 <= A <= B < " + std::to_string(seq.frame_count));
      first = a, last = b;
    }
    if (fs::exists(output) && !fs::is_directory(output)) return InvalidArgument(output + " exists and is not a directory");
    std::error_code ec;
    fs::create_directories(output, ec);
    if (ec) return IoError("cannot create " + output + ": " + ec.message());

    const ReconstructMethod method = method_name == "paper" ? ReconstructMethod::kPaper : ReconstructMethod::kSkin;
    WriteOptions wo;
    wo.format = format == "ply" ? MeshFormat::kPly : MeshFormat::kObj;
    std::vector<std::string> written;
    auto out_path = [&](const std::string& name) { return (fs::path(output) / name).string(); };
    if (wo.format == MeshFormat::kObj && seq.texture) {
      AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(out_path(seq.texture->file_name), common.force));
      AMRG_RETURN_IF_ERROR(WriteFileAtomic(out_path(seq.texture->file_name), seq.texture->bytes));
      AMRG_RETURN_IF_ERROR(WriteMtl(out_path("material.mtl"), wo.material_name, seq.texture->file_name));
      wo.mtl_file_name = "material.mtl";
    }
    cli::Progress progress("decode", last - first + 1);
    cli::Timer timer;
    for (uint32_t t = first; t <= last; ++t) {
      const std::string stem = t < seq.frame_names.size() ? seq.frame_names[t] : "frame_" + std::to_string(t);
      const std::string path = out_path(stem + (wo.format == MeshFormat::kPly ? ".ply" : ".obj"));
      AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(path, common.force));
      AMRG_ASSIGN_OR_RETURN(Frame frame, DecodeFrame(seq, t, method));
      AMRG_RETURN_IF_ERROR(WriteFrame(frame, path, wo));
      progress.Update(t - first + 1);
    }
    progress.Finish();
    std::printf("%s: wrote frames %u..%u (%u) to %s as %s, method %s, %.1f ms/frame\n", input.c_str(), first, last,
                last - first + 1, output.c_str(), format.c_str(), method_name.c_str(),
                1000.0 * timer.Seconds() / (last - first + 1));
    return Status::Ok();
  });
}

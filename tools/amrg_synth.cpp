// amrg-synth OUT_DIR: writes the project's test sequence (an articulated
// figure walking; see include/amrg/synth.h) as frame_0000.obj ... .
#include <algorithm>
#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>
#include <vector>

#include "amrg/io.h"
#include "amrg/synth.h"
#include "cli_common.h"

namespace fs = std::filesystem;
using amrg::Status;

namespace {

std::string FrameFileName(int t, const std::string& ext) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame_%04d", t);
  return buf + ext;
}

nlohmann::json ToJson(const amrg::Vec3& p) { return {p.x(), p.y(), p.z()}; }

// frame_DDDD[D...].obj|ply[.gz]: the names this tool writes.
bool IsGeneratedFrameName(const std::string& name) {
  if (name.rfind("frame_", 0) != 0) return false;
  size_t i = 6, digits = 0;
  while (i < name.size() && name[i] >= '0' && name[i] <= '9') ++i, ++digits;
  if (digits < 4) return false;
  const std::string rest = name.substr(i);
  return rest == ".obj" || rest == ".ply" || rest == ".obj.gz" || rest == ".ply.gz";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "amrg-synth: writes a synthetic 3D-video sequence, an articulated figure (torso, head,\n"
      "arms, legs; 1.7 units tall, Y up) walking with swinging arms, as frame_0000.obj, ...\n"
      "Deterministic: the same options give the same bytes."};
  amrg::cli::CommonOptions common;
  amrg::cli::AddCommonOptions(app, &common);
  amrg::SynthOptions opt;
  std::string out_dir, format = "obj", truth_path;
  bool gzip = false;
  app.add_option("OUT_DIR", out_dir, "Output directory (created if missing)")->required();
  app.add_option("--frames", opt.frames, "Number of frames")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  app.add_option("--triangles", opt.triangles, "Approximate triangle count of frame 0")
      ->capture_default_str()
      ->check(CLI::Range(size_t{2000}, size_t{20000000}));
  app.add_flag("--remesh", opt.remesh,
               "Tessellate every frame anew (vertex count and connectivity change per frame)");
  app.add_flag("--contact", opt.contact,
               "Left hand touches the left hip from 40% to 60% of the sequence "
               "(with --remesh the surfaces merge: a topology change)");
  app.add_flag("--texture", opt.texture,
               std::string("Per-corner UVs, ") + amrg::kFigureTextureFile + " and (OBJ) " +
                   amrg::kFigureMtlFile);
  app.add_option("--texture-size", opt.texture_size, "Texture image size in pixels")
      ->capture_default_str()
      ->check(CLI::Range(16, 16384));
  app.add_option("--materials", opt.materials,
                 "Materials by body part, head to feet, each its own texture figure_texture_K.png "
                 "(implies --texture)")
      ->capture_default_str()
      ->check(CLI::Range(1, amrg::kFigureBoneCount));
  app.add_flag("--colors", opt.vertex_colors, "Per-vertex colours");
  app.add_flag("--pieces", opt.pieces,
               "Export the figure as a game character comes: many unwelded open pieces (by bone and band; "
               "seams duplicated, two in three pushed a few mm apart) plus --decorations small pieces "
               "(buttons, eyes, feathers) just off the surface");
  app.add_option("--decorations", opt.decorations, "Small pieces with --pieces")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  app.add_option("--fps", opt.fps, "Frames per second of the animation")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", opt.seed, "Seed (gait variation, remesh grid offsets)")
      ->capture_default_str();
  app.add_option("--format", format, "Frame file format")
      ->capture_default_str()
      ->check(CLI::IsMember({"obj", "ply"}));
  app.add_flag("--gzip", gzip, "Gzip the frame files (.obj.gz / .ply.gz)");
  app.add_option("--truth", truth_path,
                 "Write the ground truth (joint positions, hand, contact per frame; the bone of "
                 "every vertex) as JSON");

  return amrg::cli::RunTool(argc, argv, app, [&]() -> Status {
    amrg::cli::Timer timer;
    if (opt.materials > 1) opt.texture = true;
    const std::string ext = (format == "obj" ? ".obj" : ".ply") + std::string(gzip ? ".gz" : "");
    // Output checks before any work.
    std::error_code ec;
    if (fs::exists(out_dir, ec) && !fs::is_directory(out_dir, ec))
      return amrg::InvalidArgument(out_dir + ": exists and is not a directory");
    std::vector<fs::path> stale;
    if (fs::exists(out_dir, ec)) {
      for (const fs::directory_entry& e : fs::directory_iterator(out_dir, ec)) {
        const std::string name = e.path().filename().string();
        if (IsGeneratedFrameName(name) ||
            ((name == amrg::kFigureTextureFile || name == amrg::kFigureMtlFile ||
              name.rfind("figure_texture_", 0) == 0) &&
             opt.texture))
          stale.push_back(e.path());
      }
      if (!stale.empty() && !common.force)
        return amrg::InvalidArgument(out_dir + ": already holds a sequence (" +
                                     stale.front().filename().string() +
                                     ", ...); use --force to replace it");
    }
    if (!truth_path.empty()) AMRG_RETURN_IF_ERROR(amrg::cli::CheckOutputPath(truth_path, common.force));

    auto gen_or = amrg::FigureGenerator::Create(opt);
    if (!gen_or.ok()) return gen_or.status();
    const amrg::FigureGenerator& gen = *gen_or;

    fs::create_directories(out_dir, ec);
    if (ec) return amrg::IoError(out_dir + ": cannot create (" + ec.message() + ")");
    for (const fs::path& p : stale) fs::remove(p, ec);  // a shorter run leaves no old frames
    if (!stale.empty())
      amrg::cli::Log(amrg::cli::LogLevel::kDetail, "removed %zu files of the previous sequence",
                     stale.size());

    amrg::WriteOptions wopt;
    wopt.format = format == "obj" ? amrg::MeshFormat::kObj : amrg::MeshFormat::kPly;
    AMRG_RETURN_IF_ERROR(amrg::WriteFigureMaterials(gen, out_dir, &wopt));

    // Frames are independent: a few workers make and write them.
    const int workers = std::max(
        1, std::min(opt.frames, common.threads > 0
                                    ? common.threads
                                    : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))));
    std::vector<Status> status(opt.frames);
    std::vector<amrg::FigureTruth> truth(truth_path.empty() ? 0 : opt.frames);
    std::vector<size_t> vertices(opt.frames), triangles(opt.frames);
    std::atomic<int> next{0}, done{0};
    std::atomic<bool> failed{false};
    std::mutex progress_mutex;
    amrg::cli::Progress progress("synth", static_cast<size_t>(opt.frames));
    auto work = [&] {
      for (int t; !failed && (t = next++) < opt.frames;) {
        auto ff = gen.MakeFrame(t);
        if (!ff.ok()) {
          status[t] = ff.status();
          failed = true;
          return;
        }
        vertices[t] = ff->frame.vertex_count();
        triangles[t] = ff->frame.triangle_count();
        status[t] = amrg::WriteFrame(ff->frame, (fs::path(out_dir) / FrameFileName(t, ext)).string(), wopt);
        if (!status[t].ok()) {
          failed = true;
          return;
        }
        if (!truth.empty()) {
          truth[t] = std::move(ff->truth);
          if (opt.remesh) truth[t].vertex_bone.clear(), truth[t].vertex_piece.clear();  // per frame: too big for JSON
        }
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress.Update(static_cast<size_t>(++done));
      }
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < workers; ++w) pool.emplace_back(work);
    work();
    for (std::thread& th : pool) th.join();
    progress.Finish();
    for (const Status& s : status)
      if (!s.ok()) return s;

    if (!truth_path.empty()) {
      nlohmann::json j;
      nlohmann::json bones = nlohmann::json::array(), parents = nlohmann::json::array();
      for (int b = 0; b < amrg::kFigureBoneCount; ++b) {
        const auto bone = static_cast<amrg::FigureBone>(b);
        bones.push_back(amrg::FigureBoneName(bone));
        parents.push_back(static_cast<int>(amrg::FigureBoneParent(bone)));
      }
      j["bones"] = bones;
      j["parents"] = parents;
      j["fps"] = opt.fps;
      j["remesh"] = opt.remesh;
      nlohmann::json frames = nlohmann::json::array();
      for (int t = 0; t < opt.frames; ++t) {
        const amrg::FigureTruth& g = truth[t];
        nlohmann::json heads = nlohmann::json::array(), tails = nlohmann::json::array();
        for (int b = 0; b < amrg::kFigureBoneCount; ++b) {
          heads.push_back(ToJson(g.bone_head[b]));
          tails.push_back(ToJson(g.bone_tail[b]));
        }
        frames.push_back({{"frame", t},
                          {"contact", g.contact},
                          {"hand_left", ToJson(g.hand_left)},
                          {"hand_right", ToJson(g.hand_right)},
                          {"hip_left", ToJson(g.hip_left)},
                          {"bone_head", heads},
                          {"bone_tail", tails}});
      }
      j["frames"] = frames;
      if (!opt.remesh) {
        std::vector<int> vb;
        for (amrg::FigureBone b : truth[0].vertex_bone) vb.push_back(static_cast<int>(b));
        j["vertex_bone"] = vb;  // the same for every frame
        if (opt.pieces) j["vertex_piece"] = truth[0].vertex_piece;
      }
      AMRG_RETURN_IF_ERROR(amrg::cli::WriteJsonFile(truth_path, j));
    }

    const auto [vmin, vmax] = std::minmax_element(vertices.begin(), vertices.end());
    std::printf("amrg-synth: %d frames (%s) in %s\n", opt.frames,
                opt.remesh ? "remeshed per frame" : "consistent connectivity", out_dir.c_str());
    if (*vmin == *vmax)
      std::printf("  %zu vertices, %zu triangles per frame\n", *vmin, triangles[0]);
    else
      std::printf("  %zu..%zu vertices, frame 0: %zu triangles\n", *vmin, *vmax, triangles[0]);
    std::printf("  grid spacing %.4g, seed %llu, %g fps%s%s%s%s\n", gen.grid_spacing(),
                static_cast<unsigned long long>(opt.seed), opt.fps,
                opt.contact ? ", hand-hip contact" : "", opt.materials > 1 ? ", materials" : opt.texture ? ", texture" : "",
                opt.vertex_colors ? ", vertex colours" : "",
                opt.pieces ? (", in pieces with " + std::to_string(opt.decorations) + " decorations").c_str() : "");
    std::printf("  %.2f s (%.1f ms per frame)\n", timer.Seconds(), timer.Millis() / opt.frames);
    return Status::Ok();
  });
}

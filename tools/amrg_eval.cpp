// amrg-eval ORIGINAL_DIR (DECODED_DIR | IN.amrg): compression ratio and
// geometric error of a decoded sequence; docs/METRICS.md defines the numbers.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "amrg/io.h"
#include "amrg/metrics.h"
#include "cli_common.h"

namespace fs = std::filesystem;
using amrg::Status;
using nlohmann::json;

namespace {

template <typename T>
json OrNull(const std::optional<T>& v) {
  return v ? json(*v) : json(nullptr);
}

std::string Num(double v, const char* fmt = "%.10g") {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}
std::string Opt(const std::optional<double>& v, const char* fmt = "%.10g") {
  return v ? Num(*v, fmt) : std::string();
}

json OneSidedJson(const amrg::OneSidedError& e, double diagonal) {
  return {{"samples", e.samples},
          {"hausdorff_pct", 100.0 * e.hausdorff / diagonal},
          {"rms_pct", 100.0 * e.rms / diagonal},
          {"mean_pct", 100.0 * e.mean / diagonal},
          {"beyond_tau", e.beyond_tau},
          {"d1_psnr_db", amrg::Psnr(e.d1_mse, diagonal)},
          {"d2_psnr_db", amrg::Psnr(e.d2_mse, diagonal)}};
}

json ReportJson(const amrg::SequenceReport& r, const std::string& original,
                const std::string& decoded) {
  const amrg::SequenceError& s = r.sequence;
  const amrg::SizeReport& z = r.sizes;
  const auto& f = r.frames;
  json seq = {
      {"frames", s.frames},
      {"bytes", OrNull(z.bytes)},
      {"bytes_geometry", OrNull(z.bytes_geometry)},
      {"ratio_input", OrNull(z.ratio_input)},
      {"ratio_canonical", OrNull(z.ratio_canonical)},
      {"bpvf", OrNull(z.bpvf)},
      {"ratio_input_geometry", OrNull(z.ratio_input_geometry)},
      {"ratio_canonical_geometry", OrNull(z.ratio_canonical_geometry)},
      {"bpvf_geometry", OrNull(z.bpvf_geometry)},
      {"input_bytes", z.input_bytes},
      {"input_texture_bytes", z.input_texture_bytes},
      {"canonical_bytes", z.canonical_bytes},
      {"vertex_frames", z.vertex_frames},
      {"hausdorff_pct", s.hausdorff_pct},
      {"hausdorff_pct_worst_frame", s.hausdorff_worst_frame},
      {"rms_pct", s.rms_pct},
      {"rms_pct_worst", f[s.rms_worst_frame].rms_pct},
      {"rms_pct_worst_frame", s.rms_worst_frame},
      {"mean_pct", s.mean_pct},
      {"mean_pct_worst", f[s.mean_worst_frame].mean_pct},
      {"mean_pct_worst_frame", s.mean_worst_frame},
      {"overlap", s.overlap},
      {"overlap_worst", f[s.overlap_worst_frame].overlap},
      {"overlap_worst_frame", s.overlap_worst_frame},
      {"d1_psnr_db", s.d1_psnr_db},
      {"d1_psnr_db_worst", f[s.d1_worst_frame].d1_psnr_db},
      {"d1_psnr_db_worst_frame", s.d1_worst_frame},
      {"d2_psnr_db", s.d2_psnr_db},
      {"d2_psnr_db_worst", f[s.d2_worst_frame].d2_psnr_db},
      {"d2_psnr_db_worst_frame", s.d2_worst_frame},
      {"seam_gap_pct", OrNull(s.seam_gap_pct)},
      {"seam_gap_pct_worst_frame", OrNull(s.seam_gap_worst_frame)},
      {"jitter_pct", OrNull(s.jitter_pct)},
      {"jitter_pct_worst", s.jitter_worst_frame ? json(*f[*s.jitter_worst_frame].jitter_pct)
                                                : json(nullptr)},
      {"jitter_pct_worst_frame", OrNull(s.jitter_worst_frame)},
      {"vertex_rms_pct", s.vertex ? json(s.vertex->rms_pct) : json(nullptr)},
      {"vertex_rms_pct_worst",
       s.vertex ? json(f[s.vertex->rms_worst_frame].vertex->rms_pct) : json(nullptr)},
      {"vertex_rms_pct_worst_frame", s.vertex ? json(s.vertex->rms_worst_frame) : json(nullptr)},
      {"vertex_max_pct", s.vertex ? json(s.vertex->max_pct) : json(nullptr)},
      {"vertex_max_pct_worst_frame", s.vertex ? json(s.vertex->max_worst_frame) : json(nullptr)},
      {"vertex_kg_error", s.vertex ? json(s.vertex->kg_error) : json(nullptr)},
  };
  json frames = json::array();
  for (const amrg::FrameError& e : f) {
    frames.push_back({{"frame", e.frame},
                      {"hausdorff_pct", e.hausdorff_pct},
                      {"rms_pct", e.rms_pct},
                      {"mean_pct", e.mean_pct},
                      {"overlap", e.overlap},
                      {"d1_psnr_db", e.d1_psnr_db},
                      {"d2_psnr_db", e.d2_psnr_db},
                      {"seam_gap_pct", OrNull(e.seam_gap_pct)},
                      {"jitter_pct", OrNull(e.jitter_pct)},
                      {"vertex_rms_pct", e.vertex ? json(e.vertex->rms_pct) : json(nullptr)},
                      {"vertex_max_pct", e.vertex ? json(e.vertex->max_pct) : json(nullptr)},
                      {"vertices", e.vertices},
                      {"triangles", e.triangles},
                      {"decoded_vertices", e.decoded_vertices},
                      {"decoded_triangles", e.decoded_triangles},
                      {"diagonal", e.diagonal},
                      {"original_to_decoded", OneSidedJson(e.original_to_decoded, e.diagonal)},
                      {"decoded_to_original", OneSidedJson(e.decoded_to_original, e.diagonal)}});
  }
  return {{"settings",
           {{"original", original},
            {"decoded", decoded},
            {"tau", r.options.tau},
            {"samples", r.options.samples},
            {"seed", r.options.seed},
            {"psnr_cap_db", amrg::kPsnrCapDb}}},
          {"sequence", seq},
          {"frames", frames}};
}

std::string ReportCsv(const amrg::SequenceReport& r) {
  std::string s =
      "frame,vertices,triangles,decoded_vertices,decoded_triangles,diagonal,hausdorff_pct,"
      "rms_pct,mean_pct,overlap,d1_psnr_db,d2_psnr_db,seam_gap_pct,jitter_pct,vertex_rms_pct,"
      "vertex_max_pct\n";
  for (const amrg::FrameError& e : r.frames) {
    const std::string vertex_rms = e.vertex ? Num(e.vertex->rms_pct) : std::string();
    const std::string vertex_max = e.vertex ? Num(e.vertex->max_pct) : std::string();
    s += std::to_string(e.frame) + "," + std::to_string(e.vertices) + "," +
         std::to_string(e.triangles) + "," + std::to_string(e.decoded_vertices) + "," +
         std::to_string(e.decoded_triangles) + "," + Num(e.diagonal) + "," +
         Num(e.hausdorff_pct) + "," + Num(e.rms_pct) + "," + Num(e.mean_pct) + "," +
         Num(e.overlap) + "," + Num(e.d1_psnr_db) + "," + Num(e.d2_psnr_db) + "," +
         Opt(e.seam_gap_pct) + "," + Opt(e.jitter_pct) + "," + vertex_rms + "," + vertex_max +
         "\n";
  }
  return s;
}

std::string Bytes(const std::optional<uint64_t>& b) {
  return b ? std::to_string(*b) : std::string("n/a");
}
std::string Fixed(const std::optional<double>& v, const char* fmt) {
  return v ? Num(*v, fmt) : std::string("n/a");
}

void PrintTable(const amrg::SequenceReport& r) {
  const amrg::SequenceError& s = r.sequence;
  const amrg::SizeReport& z = r.sizes;
  const auto& f = r.frames;
  std::printf("sizes             bytes  ratio(input)  ratio(canonical)      bpvf\n");
  std::printf("  total    %12s  %12s  %16s  %8s\n", Bytes(z.bytes).c_str(),
              Fixed(z.ratio_input, "%.3f").c_str(), Fixed(z.ratio_canonical, "%.3f").c_str(),
              Fixed(z.bpvf, "%.3f").c_str());
  std::printf("  geometry %12s  %12s  %16s  %8s\n", Bytes(z.bytes_geometry).c_str(),
              Fixed(z.ratio_input_geometry, "%.3f").c_str(),
              Fixed(z.ratio_canonical_geometry, "%.3f").c_str(),
              Fixed(z.bpvf_geometry, "%.3f").c_str());
  std::printf("  input %llu bytes (+ %llu texture), canonical %llu bytes, %llu vertex-frames\n",
              static_cast<unsigned long long>(z.input_bytes),
              static_cast<unsigned long long>(z.input_texture_bytes),
              static_cast<unsigned long long>(z.canonical_bytes),
              static_cast<unsigned long long>(z.vertex_frames));
  std::printf("error (%% of bbox diagonal)   sequence      worst  frame\n");
  auto row = [](const char* name, double seq, double worst, size_t frame, const char* fmt) {
    std::printf("  %-26s %9s  %9s  %5zu\n", name, Num(seq, fmt).c_str(), Num(worst, fmt).c_str(),
                frame);
  };
  row("Hausdorff", s.hausdorff_pct, s.hausdorff_pct, s.hausdorff_worst_frame, "%.4f");
  row("RMS", s.rms_pct, f[s.rms_worst_frame].rms_pct, s.rms_worst_frame, "%.4f");
  row("mean", s.mean_pct, f[s.mean_worst_frame].mean_pct, s.mean_worst_frame, "%.4f");
  char eps[64];
  std::snprintf(eps, sizeof eps, "overlap eps(%g %%)", 100.0 * r.options.tau);
  row(eps, s.overlap, f[s.overlap_worst_frame].overlap, s.overlap_worst_frame, "%.5f");
  row("D1 PSNR (dB)", s.d1_psnr_db, f[s.d1_worst_frame].d1_psnr_db, s.d1_worst_frame, "%.2f");
  row("D2 PSNR (dB)", s.d2_psnr_db, f[s.d2_worst_frame].d2_psnr_db, s.d2_worst_frame, "%.2f");
  if (s.seam_gap_pct)
    row("seam gap", *s.seam_gap_pct, *s.seam_gap_pct, *s.seam_gap_worst_frame, "%.4f");
  else
    std::printf("  %-26s %9s\n", "seam gap", "n/a");
  if (s.jitter_pct)
    row("jitter", *s.jitter_pct, *f[*s.jitter_worst_frame].jitter_pct, *s.jitter_worst_frame,
        "%.4f");
  else
    std::printf("  %-26s %9s  (connectivity not consistent)\n", "jitter", "n/a");
  if (s.vertex) {
    const amrg::SequenceVertexError& v = *s.vertex;
    row("vertex RMS", v.rms_pct, f[v.rms_worst_frame].vertex->rms_pct, v.rms_worst_frame, "%.4f");
    row("vertex max", v.max_pct, v.max_pct, v.max_worst_frame, "%.4f");
    std::printf("  %-26s %9s\n", "vertex KG error (%)", Num(v.kg_error, "%.4f").c_str());
  } else {
    const auto differ = std::find_if(f.begin(), f.end(), [](const amrg::FrameError& e) {
      return e.vertices != e.decoded_vertices;
    });
    if (differ != f.end())
      std::printf(
          "  vertex metrics: not computed (frame %zu: %zu original vs %zu decoded vertices)\n",
          differ->frame, differ->vertices, differ->decoded_vertices);
  }
  if (amrg::cli::GetLogLevel() >= amrg::cli::LogLevel::kDetail) {
    std::printf("frame  vertices  dec.vert  hausdorff       rms      mean   overlap  D1 dB  D2 dB"
                "   vert.rms   vert.max\n");
    for (const amrg::FrameError& e : f)
      std::printf("%5zu  %8zu  %8zu  %9.4f  %8.4f  %8.4f  %8.5f  %5.1f  %5.1f  %9s  %9s\n",
                  e.frame, e.vertices, e.decoded_vertices, e.hausdorff_pct, e.rms_pct, e.mean_pct,
                  e.overlap, e.d1_psnr_db, e.d2_psnr_db,
                  e.vertex ? Num(e.vertex->rms_pct, "%.4f").c_str() : "n/a",
                  e.vertex ? Num(e.vertex->max_pct, "%.4f").c_str() : "n/a");
  }
}

// Blue (0) → cyan → green → yellow → red (max).
amrg::Rgb8 Ramp(double x) {
  x = std::clamp(x, 0.0, 1.0);
  const double stops[5][3] = {{0, 0, 1}, {0, 1, 1}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}};
  const double s = x * 4.0;
  const int i = std::min(3, static_cast<int>(s));
  const double u = s - i;
  auto ch = [&](int c) {
    return static_cast<uint8_t>(std::lround(255.0 * ((1 - u) * stops[i][c] + u * stops[i + 1][c])));
  };
  return amrg::Rgb8{ch(0), ch(1), ch(2)};
}

Status WriteErrorPly(const std::string& path, const amrg::Frame& decoded,
                     const std::vector<double>& distance, double diagonal, double range_pct,
                     size_t frame) {
  const double range = range_pct * diagonal / 100.0;
  std::string s = "ply\nformat ascii 1.0\n";
  s += "comment amrg-eval error map of decoded frame " + std::to_string(frame) + "\n";
  s += "comment colour = distance of each vertex to the original surface\n";
  s += "comment ramp blue (0) cyan green yellow red (" + Num(range) + " = " + Num(range_pct) +
       " % of the bbox diagonal " + Num(diagonal) + "), clamped above\n";
  s += "comment quality = distance in % of the diagonal\n";
  s += "element vertex " + std::to_string(decoded.vertex_count()) + "\n";
  s += "property float x\nproperty float y\nproperty float z\n";
  s += "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float quality\n";
  s += "element face " + std::to_string(decoded.triangle_count()) + "\n";
  s += "property list uchar int vertex_indices\nend_header\n";
  char buf[160];
  for (size_t v = 0; v < decoded.vertex_count(); ++v) {
    const amrg::Vec3& p = decoded.positions[v];
    const amrg::Rgb8 c = Ramp(range > 0 ? distance[v] / range : 0.0);
    std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g %u %u %u %.6g\n", p.x(), p.y(), p.z(), c.r, c.g,
                  c.b, 100.0 * distance[v] / diagonal);
    s += buf;
  }
  for (const amrg::Triangle& t : decoded.triangles) {
    std::snprintf(buf, sizeof buf, "3 %u %u %u\n", t[0], t[1], t[2]);
    s += buf;
  }
  return amrg::WriteFileAtomic(path, s);
}

bool HasSuffix(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

amrg::StatusOr<std::unique_ptr<amrg::FrameSource>> OpenDecoded(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return amrg::OpenFrameDirectory(path);
  if (!fs::exists(path, ec)) return amrg::NotFound(path + ": no such file or directory");
  if (!HasSuffix(path, ".amrg"))
    return amrg::InvalidArgument(path + ": expected a directory of frames or a .amrg file");
  return amrg::OpenAmrgFrameSource(path);  // the decoder's hook (metrics.h)
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "amrg-eval: compression ratio and geometric error of a decoded sequence against the\n"
      "original (Hausdorff, RMS, mean distance in % of the bbox diagonal, overlap error,\n"
      "D1/D2 PSNR, seam gap, temporal jitter; vertex-to-vertex RMS, max and Karni-Gotsman\n"
      "error when the vertex counts match). Definitions: docs/METRICS.md."};
  amrg::cli::CommonOptions common;
  amrg::cli::AddCommonOptions(app, &common);
  std::string original_dir, decoded_path, json_path, csv_path;
  amrg::EvalOptions eopt;
  long long bytes_arg = -1, bytes_geometry_arg = -1;
  std::pair<size_t, std::string> error_ply;
  double error_max_pct = 0;
  app.add_option("ORIGINAL_DIR", original_dir, "Directory of the original frames")
      ->required()
      ->check(CLI::ExistingDirectory);
  app.add_option("DECODED", decoded_path, "Directory of decoded frames, or a .amrg file")
      ->required();
  app.add_option("--tau", eopt.tau, "Overlap threshold, fraction of the bbox diagonal")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--samples", eopt.samples, "Sample points per surface per frame")
      ->capture_default_str()
      ->check(CLI::Range(size_t{100}, size_t{100000000}));
  app.add_option("--seed", eopt.seed, "Sampling seed")->capture_default_str();
  app.add_option("--json", json_path, "Write the full report as JSON");
  app.add_option("--csv", csv_path, "Write one row per frame as CSV");
  app.add_option("--error-ply", error_ply,
                 "FRAME OUT.ply: decoded frame FRAME with vertices coloured by distance to the "
                 "original surface")
      ->type_name("FRAME OUT.ply");
  app.add_option("--error-max", error_max_pct,
                 "Colour-ramp maximum for --error-ply, % of the diagonal (default: the frame's "
                 "largest vertex distance)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--bytes", bytes_arg,
                 "Compressed size in bytes to report (default: the .amrg's, or the decoded "
                 "directory's files)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--bytes-geometry", bytes_geometry_arg,
                 "Compressed size without texture (default: as --bytes when given)")
      ->check(CLI::NonNegativeNumber);

  return amrg::cli::RunTool(argc, argv, app, [&]() -> Status {
    const bool want_ply = !error_ply.second.empty();
    if (!json_path.empty()) AMRG_RETURN_IF_ERROR(amrg::cli::CheckOutputPath(json_path, common.force));
    if (!csv_path.empty()) AMRG_RETURN_IF_ERROR(amrg::cli::CheckOutputPath(csv_path, common.force));
    if (want_ply) AMRG_RETURN_IF_ERROR(amrg::cli::CheckOutputPath(error_ply.second, common.force));
    eopt.threads = common.threads;

    auto original = amrg::OpenFrameDirectory(original_dir);
    if (!original.ok()) return original.status();
    auto decoded = OpenDecoded(decoded_path);
    if (!decoded.ok()) return decoded.status();
    const size_t T = (*original)->frame_count();
    if (want_ply && error_ply.first >= T)
      return amrg::InvalidArgument("--error-ply: frame " + std::to_string(error_ply.first) +
                                   " out of range (the sequence has " + std::to_string(T) +
                                   " frames)");

    amrg::cli::Timer timer;
    amrg::cli::Progress progress("eval", T);
    auto report = amrg::EvaluateSequence(**original, **decoded, eopt,
                                         [&](size_t done, size_t) { progress.Update(done); });
    progress.Finish();
    if (!report.ok()) return report.status();
    amrg::cli::Log(amrg::cli::LogLevel::kDetail, "evaluated %zu frames in %.2f s (%.0f ms/frame)",
                   T, timer.Seconds(), timer.Millis() / static_cast<double>(T));
    if (bytes_arg >= 0) {
      report->sizes.bytes = static_cast<uint64_t>(bytes_arg);
      report->sizes.bytes_geometry = static_cast<uint64_t>(bytes_arg);
    }
    if (bytes_geometry_arg >= 0) report->sizes.bytes_geometry = static_cast<uint64_t>(bytes_geometry_arg);
    amrg::ComputeRatios(&report->sizes);

    std::printf("amrg-eval: %zu frames, %s vs %s (tau %g, %zu samples/surface)\n", T,
                original_dir.c_str(), decoded_path.c_str(), eopt.tau, eopt.samples);
    PrintTable(*report);

    if (!json_path.empty())
      AMRG_RETURN_IF_ERROR(amrg::cli::WriteJsonFile(
          json_path, ReportJson(*report, original_dir, decoded_path)));
    if (!csv_path.empty()) AMRG_RETURN_IF_ERROR(amrg::WriteFileAtomic(csv_path, ReportCsv(*report)));
    if (want_ply) {
      const size_t t = error_ply.first;
      auto o = (*original)->Load(t);
      if (!o.ok()) return o.status();
      auto d = (*decoded)->Load(t);
      if (!d.ok()) return d.status();
      auto dist = amrg::DistancesToSurface(d->positions, o->positions, o->triangles);
      if (!dist.ok()) return dist.status();
      const double diag = amrg::BoundingBoxDiagonal(o->positions);
      double range = error_max_pct;
      if (!(range > 0)) {
        const double mx = dist->empty() ? 0.0 : *std::max_element(dist->begin(), dist->end());
        range = diag > 0 ? 100.0 * mx / diag : 0.0;
      }
      AMRG_RETURN_IF_ERROR(WriteErrorPly(error_ply.second, *d, *dist, diag, range, t));
      std::printf("error map of frame %zu: %s (ramp 0 .. %.4g %% of the diagonal)\n", t,
                  error_ply.second.c_str(), range);
    }
    return Status::Ok();
  });
}

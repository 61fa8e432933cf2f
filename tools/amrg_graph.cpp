// amrg-graph MESH_FILE [--levels R] [--base-points K] [--json FILE] [--ply FILE]
//
// Builds μ and the augmented multiresolution Reeb graph of one mesh, prints a
// summary (nodes and edges per level, root attributes, time per stage) and
// optionally writes the graph as JSON and a PLY to look at in MeshLab.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/reeb_graph.h"
#include "cli_common.h"

namespace {

using namespace amrg;

nlohmann::json GraphJson(const ReebGraph& graph) {
  nlohmann::json levels = nlohmann::json::array();
  for (const ReebLevel& level : graph.level) {
    nlohmann::json nodes = nlohmann::json::array();
    for (size_t i = 0; i < level.nodes.size(); ++i) {
      const ReebNode& n = level.nodes[i];
      nodes.push_back({{"id", i},
                       {"interval", n.interval},
                       {"area", n.area},
                       {"mu", {n.mu_min, n.mu_max}},
                       {"position", {n.position.x(), n.position.y(), n.position.z()}},
                       {"extent", {n.extent.x(), n.extent.y(), n.extent.z()}},
                       {"up_n", n.up_n},
                       {"down_n", n.down_n},
                       {"up_e", n.up_e},
                       {"down_e", n.down_e},
                       {"parent", n.parent},
                       {"children", n.children},
                       {"neighbors", n.neighbors}});
      if (graph.has_color) nodes.back()["color"] = {n.color.x(), n.color.y(), n.color.z()};
    }
    levels.push_back({{"r", level.r}, {"nodes", std::move(nodes)}});
  }
  return {{"levels", std::move(levels)}};
}

// A distinct, stable colour per node id (golden-ratio hue walk).
Rgb8 NodeColor(uint32_t id) {
  const double h = std::fmod(id * 0.61803398875, 1.0) * 6.0;
  const double f = h - std::floor(h);
  const double v = 0.95, s = 0.75;
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (static_cast<int>(h)) {
    case 1: r = q, g = v, b = p; break;
    case 2: r = p, g = v, b = t; break;
    case 3: r = p, g = q, b = v; break;
    case 4: r = t, g = p, b = v; break;
    case 5: r = v, g = p, b = q; break;
    default: break;
  }
  return {static_cast<uint8_t>(r * 255), static_cast<uint8_t>(g * 255), static_cast<uint8_t>(b * 255)};
}

// ASCII PLY: the welded mesh coloured by finest node, then one vertex per
// node (white) and the finest level's edges between them.
std::string GraphPly(const CleanMesh& mesh, const ReebGraph& graph) {
  const auto& nodes = graph.finest().nodes;
  std::ostringstream out;
  out.precision(9);
  out << "ply\nformat ascii 1.0\ncomment amrg-graph: mesh coloured by finest-level node; graph nodes + edges\n"
      << "element vertex " << mesh.positions.size() + nodes.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\n"
      << "element edge " << graph.edge_count(graph.levels) << "\nproperty int vertex1\nproperty int vertex2\n"
      << "end_header\n";
  for (size_t v = 0; v < mesh.positions.size(); ++v) {
    const Rgb8 c = graph.vertex_node[v] == kInvalidIndex ? Rgb8{128, 128, 128} : NodeColor(graph.vertex_node[v]);
    const Vec3& p = mesh.positions[v];
    out << p.x() << ' ' << p.y() << ' ' << p.z() << ' ' << int(c.r) << ' ' << int(c.g) << ' ' << int(c.b) << '\n';
  }
  for (const ReebNode& n : nodes)
    out << n.position.x() << ' ' << n.position.y() << ' ' << n.position.z() << " 255 255 255\n";
  for (const Triangle& t : mesh.triangles) out << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  const size_t base = mesh.positions.size();
  for (size_t i = 0; i < nodes.size(); ++i)
    for (int m : nodes[i].neighbors)
      if (static_cast<size_t>(m) > i) out << base + i << ' ' << base + m << '\n';
  return out.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"amrg-graph: the augmented multiresolution Reeb graph of one mesh (paper §3)"};
  cli::CommonOptions common;
  cli::AddCommonOptions(app, &common);
  std::string input, json_path, ply_path;
  MuOptions mu_options;
  ReebOptions reeb_options;
  app.add_option("MESH_FILE", input, "OBJ or PLY mesh, optionally .gz")->required()->check(CLI::ExistingFile);
  app.add_option("--levels,-r", reeb_options.levels, "finest level R (2^R intervals of mu)")
      ->check(CLI::Range(0, 10))->capture_default_str();
  app.add_option("--base-points,-k", mu_options.base_points, "base points K for mu")
      ->check(CLI::Range(1, 4096))->capture_default_str();
  app.add_option("--fragment-share", reeb_options.fragment_share,
                 "leaf nodes below this share of their component's area merge into their neighbour")
      ->check(CLI::Range(0.0, 0.49))->capture_default_str();
  app.add_option("--json", json_path, "write the graph as JSON");
  app.add_option("--ply", ply_path, "write the mesh coloured by node plus the graph edges (PLY)");

  return cli::RunTool(argc, argv, app, [&]() -> Status {
    if (!json_path.empty()) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(json_path, common.force));
    if (!ply_path.empty()) AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(ply_path, common.force));
    mu_options.threads = common.threads;

    // One frame in a fresh process: its heap mapped up front (PrefaultHeap),
    // about what the read takes (3 bytes per byte of OBJ text; a .gz holds
    // about 4 of them per byte) and then what cleaning, μ and the graph take
    // (150 bytes per triangle): samba frame 0 1 228 → 230 page faults,
    // 30.9 → 25.3 ms (docs/PERFORMANCE.md).
    constexpr size_t kMaxPrefault = size_t{64} << 20;
    std::error_code size_error;
    const uintmax_t file_bytes = std::filesystem::file_size(input, size_error);
    const bool gz = input.size() > 3 && input.compare(input.size() - 3, 3, ".gz") == 0;
    if (!size_error) cli::PrefaultHeap(std::min<uintmax_t>(kMaxPrefault, 3 * (gz ? 4 : 1) * file_bytes));
    cli::Timer timer;
    ReadReport read_report;
    AMRG_ASSIGN_OR_RETURN(Frame frame, ReadFrame(input, &read_report));
    cli::PrefaultHeap(std::min<size_t>(kMaxPrefault, 150 * frame.triangle_count()));
    const double t_read = timer.Millis();
    timer.Reset();
    AMRG_ASSIGN_OR_RETURN(CleanMesh mesh, CleanFrame(frame));
    const double t_clean = timer.Millis();
    timer.Reset();
    AMRG_ASSIGN_OR_RETURN(MuField mu, ComputeMu(mesh, mu_options));
    const double t_mu = timer.Millis();
    timer.Reset();
    AMRG_ASSIGN_OR_RETURN(ReebGraph graph, BuildReebGraph(mesh, mu, reeb_options));
    const double t_graph = timer.Millis();

    std::printf("%s: %zu vertices, %zu triangles (%zu welded vertices, %zu components, %zu tiny)\n",
                input.c_str(), frame.vertex_count(), frame.triangle_count(), mesh.positions.size(),
                mesh.report.components, mesh.report.tiny_components);
    if (read_report.duplicated_vertices || mesh.report.degenerate_faces || mesh.report.nonfinite_vertices)
      std::printf("repairs: %zu vertices duplicated for non-manifold faces, %zu degenerate faces dropped, "
                  "%zu non-finite vertices\n",
                  read_report.duplicated_vertices, mesh.report.degenerate_faces, mesh.report.nonfinite_vertices);
    std::printf("mu: K = %zu base points; graph: R = %d, %zu leaf fragments merged\n", mu.base_points.size(),
                graph.levels, graph.merged_fragments);
    std::printf("%5s %7s %7s\n", "level", "nodes", "edges");
    for (int r = 0; r <= graph.levels; ++r)
      std::printf("%5d %7zu %7zu\n", r, graph.level[r].nodes.size(), graph.edge_count(r));
    for (size_t i = 0; i < graph.level[0].nodes.size(); ++i) {
      const ReebNode& root = graph.level[0].nodes[i];
      std::printf("root %zu: area %.4f, Up_N %d, Down_N %d, Up_E %d, Down_E %d\n", i, root.area, root.up_n,
                  root.down_n, root.up_e, root.down_e);
    }
    std::printf("time: read %.1f ms, clean %.1f ms, mu %.1f ms, graph %.1f ms\n", t_read, t_clean, t_mu, t_graph);

    if (!json_path.empty()) AMRG_RETURN_IF_ERROR(cli::WriteJsonFile(json_path, GraphJson(graph)));
    if (!ply_path.empty()) AMRG_RETURN_IF_ERROR(WriteFileAtomic(ply_path, GraphPly(mesh, graph)));
    return Status::Ok();
  });
}

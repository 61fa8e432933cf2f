// The encoder: read → clean → μ → graph → track (streaming, one frame at a
// time) → per segment: canonical base mesh, graph description, quantised
// tracks, skin binding. See include/amrg/codec.h.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <unordered_map>

#include "amrg/clean.h"
#include "amrg/codec.h"
#include "amrg/io.h"
#include "amrg/texture.h"
#include "amrg/version.h"

namespace amrg {

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// "dir/frame_0003.obj.gz" → "frame_0003".
std::string FrameStem(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".gz", ".obj", ".ply", ".OBJ", ".PLY"})
    if (name.size() > std::strlen(ext) && name.compare(name.size() - std::strlen(ext), std::string::npos, ext) == 0)
      name.resize(name.size() - std::strlen(ext));
  return name;
}

std::string MediaType(const std::string& file_name) {
  std::string ext = std::filesystem::path(file_name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".png") return "image/png";
  return "";
}

// What the encoder keeps of a segment's base frame while the rest streams by.
struct BaseFrame {
  Frame frame;
  std::vector<uint32_t> frame_to_welded;
  std::vector<uint32_t> welded_node;  // graph.vertex_node
};

// Node of each canonical (Draco-decoded) vertex: the node of the nearest
// original vertex. Draco only quantises and reorders, so the nearest original
// vertex is the vertex itself (or a seam twin at the same position).
std::vector<uint32_t> CanonicalVertexNodes(const Frame& canonical, const BaseFrame& base,
                                           const std::unordered_map<uint32_t, uint32_t>& node_to_track) {
  const auto& src = base.frame.positions;
  const double diag = std::max(BoundingBoxDiagonal(src), 1e-12);
  const double cell = diag / 256.0;
  auto key = [&](const Vec3& p) {
    return std::array<int64_t, 3>{static_cast<int64_t>(std::floor(p.x() / cell)),
                                  static_cast<int64_t>(std::floor(p.y() / cell)),
                                  static_cast<int64_t>(std::floor(p.z() / cell))};
  };
  struct Hash {
    size_t operator()(const std::array<int64_t, 3>& k) const {
      return static_cast<size_t>(k[0] * 73856093 ^ k[1] * 19349663 ^ k[2] * 83492791);
    }
  };
  std::unordered_map<std::array<int64_t, 3>, std::vector<uint32_t>, Hash> grid;
  for (uint32_t v = 0; v < src.size(); ++v)
    if (base.frame_to_welded[v] != kInvalidIndex) grid[key(src[v])].push_back(v);
  std::vector<uint32_t> out(canonical.positions.size(), kInvalidIndex);
  for (size_t c = 0; c < canonical.positions.size(); ++c) {
    const Vec3& p = canonical.positions[c];
    const auto k = key(p);
    uint32_t best = kInvalidIndex;
    double best_d = 1e300;
    for (int64_t dx = -1; dx <= 1; ++dx)
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dz = -1; dz <= 1; ++dz) {
          auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
          if (it == grid.end()) continue;
          for (uint32_t v : it->second) {
            const double d = (src[v] - p).squaredNorm();
            if (d < best_d || (d == best_d && v < best)) best_d = d, best = v;
          }
        }
    if (best == kInvalidIndex) continue;
    const uint32_t node = base.welded_node[base.frame_to_welded[best]];
    auto it = node_to_track.find(node);
    if (it != node_to_track.end()) out[c] = it->second;
  }
  return out;
}

StatusOr<EncodedSegment> PackSegment(const TrackSegment& track, const BaseFrame& base,
                                     const EncoderOptions& options) {
  EncodedSegment seg;
  seg.first_frame = static_cast<uint32_t>(track.first_frame);
  seg.frame_count = static_cast<uint32_t>(track.frame_count());
  AMRG_ASSIGN_OR_RETURN(seg.base_mesh, EncodeBaseMeshCanonical(base.frame, options.base_mesh));

  const uint32_t n = static_cast<uint32_t>(track.nodes.size());
  std::unordered_map<uint32_t, uint32_t> node_to_track;
  for (uint32_t i = 0; i < n; ++i) node_to_track[track.nodes[i].id] = i;

  seg.graph.nodes.resize(n);
  for (uint32_t i = 0; i < n; ++i) {
    const NodeTrack& node = track.nodes[i];
    GraphNode& g = seg.graph.nodes[i];
    g.level = static_cast<uint8_t>(track.levels);
    g.interval = static_cast<uint32_t>(node.interval);
    for (uint32_t id : node.neighbors) {
      auto it = node_to_track.find(id);
      if (it != node_to_track.end() && track.nodes[it->second].interval < node.interval)
        g.lower_neighbors.push_back(it->second);
    }
    std::sort(g.lower_neighbors.begin(), g.lower_neighbors.end());
  }
  seg.graph.vertex_node = CanonicalVertexNodes(seg.base_mesh.mesh, base, node_to_track);

  NodeTracks tracks;
  tracks.node_count = n;
  tracks.frame_count = seg.frame_count;
  tracks.step = options.track_step_share * std::max(BoundingBoxDiagonal(base.frame.positions), 1e-9);
  for (uint32_t t = 0; t < seg.frame_count; ++t)
    for (uint32_t i = 0; i < n; ++i) {
      const NodePose& pose = track.nodes[i].poses[t];
      tracks.positions.push_back(pose.position);
      if (options.store_rotations) tracks.rotations.push_back(pose.rotation.normalized());
      tracks.status.push_back(pose.status);
    }
  AMRG_ASSIGN_OR_RETURN(seg.tracks, QuantizeTracks(tracks));
  // The skin binding is not stored: the decoder derives it from the canonical
  // base mesh and vertex_node, deterministically (BindSegment). Storing it
  // cost more than the base mesh itself (28 KB vs 15 KB at 10k triangles).
  return seg;
}

}  // namespace

StatusOr<EncodedSequence> EncodeFrames(const std::string& frames_dir, const EncoderOptions& options,
                                       EncodeReport* report) {
  EncodeReport local;
  EncodeReport& rep = report ? *report : local;
  rep = EncodeReport();
  AMRG_ASSIGN_OR_RETURN(std::vector<std::string> files, ListFrames(frames_dir));

  EncodedSequence seq;
  seq.frame_count = static_cast<uint32_t>(files.size());
  seq.fps = options.fps;
  seq.encoder = std::string("amrg ") + kVersionString;
  Tracker tracker(options.tracker);
  std::vector<BaseFrame> bases;
  for (size_t i = 0; i < files.size(); ++i) {
    auto t0 = std::chrono::steady_clock::now();
    ReadReport read;
    auto frame = ReadFrame(files[i], &read);
    if (!frame.ok()) return frame.status();
    rep.t_read += Seconds(t0);
    rep.input_bytes += read.input_bytes;
    rep.duplicated_vertices += read.duplicated_vertices;
    rep.canonical_bytes += 12 * frame->positions.size() + 12 * frame->triangles.size() + 8 * frame->uvs.size();
    seq.frame_names.push_back(FrameStem(files[i]));

    t0 = std::chrono::steady_clock::now();
    auto mesh = CleanFrame(*frame);
    if (!mesh.ok()) return Status(mesh.status().code(), files[i] + ": " + mesh.status().message());
    rep.t_clean += Seconds(t0);
    rep.degenerate_faces += mesh->report.degenerate_faces;
    rep.nonfinite_vertices += mesh->report.nonfinite_vertices;
    rep.tiny_components += mesh->report.tiny_components;

    t0 = std::chrono::steady_clock::now();
    auto mu = ComputeMu(*mesh, options.mu);
    if (!mu.ok()) return Status(mu.status().code(), files[i] + ": " + mu.status().message());
    rep.t_mu += Seconds(t0);
    t0 = std::chrono::steady_clock::now();
    auto graph = BuildReebGraph(*mesh, *mu, options.reeb);
    if (!graph.ok()) return Status(graph.status().code(), files[i] + ": " + graph.status().message());
    rep.t_graph += Seconds(t0);

    t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(tracker.Push(static_cast<int>(i), *mesh, *mu, *graph));
    rep.t_track += Seconds(t0);
    if (tracker.current().first_frame == static_cast<int>(i)) {
      // Frame i is the base frame of a new segment: keep what packing needs.
      if (i == 0 && !frame->texture_path.empty()) {
        AMRG_ASSIGN_OR_RETURN(TextureInfo info, InspectTexture(frame->texture_path));
        rep.texture_width = info.width;
        rep.texture_height = info.height;
        auto bytes = options.texture_quality > 0 ? TranscodeTextureToJpeg(frame->texture_path, options.texture_quality)
                                                 : ReadFileMaybeGzip(frame->texture_path);
        if (!bytes.ok()) return IoError("texture " + frame->texture_path + ": " + bytes.status().message());
        EncodedTexture tex;
        tex.file_name = std::filesystem::path(frame->texture_path).filename().string();
        if (options.texture_quality > 0)
          tex.file_name = std::filesystem::path(tex.file_name).replace_extension(".jpg").string();
        tex.media_type = MediaType(tex.file_name);
        tex.bytes = std::move(bytes).value();
        seq.texture = std::move(tex);
      }
      bases.push_back({std::move(frame).value(), mesh->frame_to_welded, graph->vertex_node});
    }
    if (options.progress) options.progress(i + 1, files.size());
  }

  auto t0 = std::chrono::steady_clock::now();
  std::vector<TrackSegment> tracks = tracker.Finish();
  if (tracks.size() != bases.size())
    return Internal("encoder: " + std::to_string(tracks.size()) + " segments tracked but " +
                    std::to_string(bases.size()) + " base frames kept");
  for (size_t s = 0; s < tracks.size(); ++s) {
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackSegment(tracks[s], bases[s], options));
    rep.nodes += seg.tracks.node_count;
    rep.predicted_node_frames += tracks[s].predicted_node_frames();
    rep.node_frames += static_cast<size_t>(seg.tracks.node_count) * seg.frame_count;
    seq.segments.push_back(std::move(seg));
  }
  seq.source_bytes = rep.input_bytes;
  rep.t_pack = Seconds(t0);
  rep.frames = files.size();
  rep.segments = seq.segments.size();
  return seq;
}

StatusOr<std::string> EncodeToBytes(const std::string& frames_dir, const EncoderOptions& options,
                                    EncodeReport* report) {
  AMRG_ASSIGN_OR_RETURN(EncodedSequence seq, EncodeFrames(frames_dir, options, report));
  AMRG_ASSIGN_OR_RETURN(std::string bytes, WriteContainer(seq));
  if (report) {
    AMRG_ASSIGN_OR_RETURN(PartSizes parts, MeasureParts(seq));
    report->bytes_total = bytes.size();
    report->bytes_base_mesh = parts.base_mesh;
    report->bytes_texture = parts.texture;
    report->bytes_binding = parts.binding;
    report->bytes_tracks = parts.tracks;
    report->bytes_graph = parts.graph;
  }
  return bytes;
}

StatusOr<PartSizes> MeasureParts(const EncodedSequence& sequence) {
  PartSizes p;
  if (sequence.texture) p.texture = sequence.texture->bytes.size();
  for (const EncodedSegment& s : sequence.segments) {
    p.base_mesh += s.base_mesh.bytes.size();
    AMRG_ASSIGN_OR_RETURN(std::string tracks, EncodeTracks(s.tracks));
    AMRG_ASSIGN_OR_RETURN(std::string graph, EncodeGraph(s.graph));
    p.tracks += tracks.size();
    p.graph += graph.size();
    if (!s.binding.vertices.empty()) {
      AMRG_ASSIGN_OR_RETURN(std::string skin, EncodeSkinBinding(s.binding, s.tracks.node_count));
      p.binding += skin.size();
    }
  }
  p.total = p.base_mesh + p.texture + p.binding + p.tracks + p.graph;
  return p;
}

}  // namespace amrg

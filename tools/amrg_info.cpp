// amrg-info IN.amrg [--json]
//
// What is inside an .amrg file: header and version, every chunk (type,
// offset, length, CRC), the sequence (frames, fps, names), each segment
// (frames, base mesh, nodes, tracks) and the bytes per part. A damaged file
// is listed as far as its framing allows, then reported as one error line.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "amrg/container.h"
#include "amrg/join.h"
#include "amrg/version.h"
#include "cli_common.h"

namespace {

using amrg::ChunkInfo;
using nlohmann::json;

amrg::StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return amrg::NotFound(path + ": cannot open");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) return amrg::IoError(path + ": read error");
  return s.str();
}

// Bytes per part from the chunk listing (payload bytes; framing counted apart).
struct Parts {
  uint64_t base_mesh = 0, texture = 0, binding = 0, tracks = 0, graph = 0, corrections = 0, patches = 0,
           header = 0, frame_index = 0, other = 0, framing = 0;
  uint64_t total_without_texture(uint64_t file) const { return file - texture; }
};

Parts CountParts(const std::vector<ChunkInfo>& chunks) {
  Parts p;
  p.framing = 12;  // file header
  for (const ChunkInfo& c : chunks) {
    p.framing += 12;
    if (!c.known) p.other += c.length;
    else if (c.type == "BMSH" || c.type == "CUVS" || c.type == "FMAT") p.base_mesh += c.length;
    else if (c.type == "TEXR" || c.type == "TEXA") p.texture += c.length;
    else if (c.type == "SKIN" || c.type == "SKNP") p.binding += c.length;
    else if (c.type == "TRCK") p.tracks += c.length;
    else if (c.type == "GRPH") p.graph += c.length;
    else if (amrg::IsCorrectionsChunk(c.type)) p.corrections += c.length;
    else if (c.type == "PTCH" || c.type == "PTCA") p.patches += c.length;
    else if (c.type == "FIDX") p.frame_index += c.length;
    else p.header += c.length;  // HEAD, MATL, SEGM, END
  }
  return p;
}

json ChunksJson(const std::vector<ChunkInfo>& chunks) {
  json a = json::array();
  for (size_t i = 0; i < chunks.size(); ++i) {
    const ChunkInfo& c = chunks[i];
    a.push_back({{"index", i}, {"type", c.type}, {"offset", c.offset}, {"length", c.length}, {"crc_ok", c.crc_ok},
                 {"known", c.known}, {"segment", c.segment}});
  }
  return a;
}

void PrintChunks(const std::vector<ChunkInfo>& chunks) {
  std::printf("chunks: %zu\n  %5s %10s  %-4s %10s  %-4s  %s\n", chunks.size(), "#", "offset", "type", "length", "crc",
              "segment");
  for (size_t i = 0; i < chunks.size(); ++i) {
    const ChunkInfo& c = chunks[i];
    std::printf("  %5zu %10llu  %-4s %10u  %-4s  %s%s\n", i, static_cast<unsigned long long>(c.offset), c.type.c_str(),
                c.length, c.crc_ok ? "ok" : "BAD", c.segment >= 0 ? std::to_string(c.segment).c_str() : "-",
                c.known ? "" : "  (unknown: skipped)");
  }
}

std::string FormatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string HumanBytes(uint64_t b) {
  char buf[32];
  if (b >= 10 * 1024 * 1024) std::snprintf(buf, sizeof buf, "%.1f MB", b / 1048576.0);
  else if (b >= 10 * 1024) std::snprintf(buf, sizeof buf, "%.1f KB", b / 1024.0);
  else std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(b));
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"amrg-info: show what is inside an .amrg file, chunk by chunk"};
  amrg::cli::CommonOptions common;
  amrg::cli::AddCommonOptions(app, &common);
  std::string input;
  bool as_json = false;
  app.add_option("IN", input, "input .amrg file")->required();
  app.add_flag("--json", as_json, "print JSON instead of text");
  amrg::DecodeBudget budget;
  amrg::cli::AddBudgetOptions(app, &budget);

  return amrg::cli::RunTool(argc, argv, app, [&]() -> amrg::Status {
    AMRG_ASSIGN_OR_RETURN(std::string bytes, ReadWholeFile(input));
    AMRG_ASSIGN_OR_RETURN(amrg::ContainerHeader header, amrg::ReadContainerHeader(bytes));

    std::vector<ChunkInfo> chunks;
    auto listed = amrg::ListChunks(bytes, &chunks);
    if (listed.ok()) chunks = *listed;
    const amrg::Status framing = listed.ok() ? amrg::Status::Ok() : listed.status();
    auto sequence = framing.ok() ? amrg::ReadContainer(bytes, budget) : amrg::StatusOr<amrg::EncodedSequence>(framing);
    const Parts parts = CountParts(chunks);

    json j;
    j["file"] = input;
    j["file_bytes"] = bytes.size();
    j["format"] = {{"major", header.format_major}, {"minor", header.format_minor}};
    j["reader_format"] = std::to_string(amrg::kFormatMajor) + "." + std::to_string(amrg::kFormatMinor);
    j["chunks"] = ChunksJson(chunks);
    j["bytes"] = {{"base_mesh", parts.base_mesh}, {"texture", parts.texture}, {"binding", parts.binding},
                  {"tracks", parts.tracks},       {"graph", parts.graph},     {"corrections", parts.corrections},
                  {"patches", parts.patches},     {"header", parts.header},       {"frame_index", parts.frame_index},
                  {"unknown_chunks", parts.other}, {"framing", parts.framing}, {"total", bytes.size()},
                  {"total_without_texture", parts.total_without_texture(bytes.size())}};
    if (sequence.ok()) {
      const amrg::EncodedSequence& s = *sequence;
      json seq = {{"frames", s.frame_count}, {"fps", s.fps},          {"segments", s.segments.size()},
                  {"encoder", s.encoder},    {"source_bytes", s.source_bytes},
                  {"frame_index", parts.frame_index > 0},
                  {"frame_names", s.frame_names.empty() ? json(nullptr)
                                                        : json({s.frame_names.front(), s.frame_names.back()})}};
      if (s.source_bytes > 0 && parts.total_without_texture(bytes.size()) > 0) {
        seq["ratio_without_texture"] =
            static_cast<double>(s.source_bytes) / static_cast<double>(parts.total_without_texture(bytes.size()));
      }
      if (!s.materials.empty()) {
        nlohmann::json materials = nlohmann::json::array();
        for (const amrg::EncodedMaterial& m : s.materials)
          materials.push_back({{"name", m.name}, {"texture", m.texture == amrg::kInvalidIndex ? -1 : int64_t{m.texture}}});
        seq["materials"] = materials;
        nlohmann::json extra = nlohmann::json::array();
        for (const amrg::EncodedTexture& t : s.extra_textures)
          extra.push_back({{"file_name", t.file_name}, {"media_type", t.media_type}, {"bytes", t.bytes.size()}});
        seq["extra_textures"] = extra;
      }
      if (s.texture) {
        seq["texture"] = {{"file_name", s.texture->file_name}, {"media_type", s.texture->media_type},
                          {"bytes", s.texture->bytes.size()}};
      }
      json segs = json::array();
      for (size_t i = 0; i < s.segments.size(); ++i) {
        const amrg::EncodedSegment& g = s.segments[i];
        const amrg::Frame& m = g.base_mesh.mesh;
        segs.push_back({{"index", i},
                        {"first_frame", g.first_frame},
                        {"frames", g.frame_count},
                        {"vertices", m.positions.size()},
                        {"triangles", m.triangles.size()},
                        {"uvs", m.uvs.size()},
                        {"colors", m.has_colors()},
                        {"nodes", g.graph.nodes.size()},
                        {"vertex_node", !g.graph.vertex_node.empty()},
                        {"binding", g.binding.vertices.empty() ? "derived at decode" : "stored"},
                        {"rotations", !g.tracks.rotations.empty()},
                        {"track_step", g.tracks.step},
                        {"extra_chunks", g.extra_chunks.size()}});
      }
      seq["segment_list"] = segs;
      if (auto first = amrg::SequenceFirstFrame(s); first.ok()) seq["first_frame"] = *first;  // of a chunk (frst)
      j["sequence"] = seq;
    }
    uint64_t color_bytes = 0;
    if (sequence.ok()) {
      for (const amrg::EncodedSegment& g : sequence->segments) {
        auto c = amrg::EstimateBaseMeshColorBytes(g.base_mesh.bytes);
        if (c.ok()) color_bytes += *c;
      }
      j["bytes"]["colors_in_base_mesh_estimate"] = color_bytes;
    }
    j["ok"] = sequence.ok();

    if (as_json) {
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("file: %s (%s), format %u.%u (reader %u.%u)\n", input.c_str(), HumanBytes(bytes.size()).c_str(),
                  header.format_major, header.format_minor, amrg::kFormatMajor, amrg::kFormatMinor);
      if (sequence.ok()) {
        const amrg::EncodedSequence& s = *sequence;
        std::printf("sequence: %u frames, %s fps, %zu segment(s), encoder \"%s\"\n", s.frame_count,
                    s.fps > 0 ? FormatNumber(s.fps).c_str() : "unknown", s.segments.size(), s.encoder.c_str());
        if (!s.frame_names.empty()) {
          std::printf("frame names: %s .. %s\n", s.frame_names.front().c_str(), s.frame_names.back().c_str());
        }
        if (!s.segments.empty()) {
          const bool indexed = std::any_of(chunks.begin(), chunks.end(), [](const ChunkInfo& c) { return c.type == "FIDX"; });
          std::printf(indexed ? "frame index: yes (FIDX): a decoder reads only the segments it needs\n"
                              : "frame index: none (written before format 1.3): segments are found by walking the "
                                "chunks\n");
        }
        const auto first = amrg::SequenceFirstFrame(s);
        if (!first.ok())
          std::printf("chunk: %s\n", first.status().message().c_str());
        else if (*first > 0 && s.frame_count > 0)
          std::printf("chunk: frames %u..%u of a longer sequence (frst; docs/CHUNKS.md)\n", *first,
                      *first + s.frame_count - 1);
        if (s.texture) {
          std::printf("texture: %s (%s), %s\n", s.texture->file_name.c_str(),
                      s.texture->media_type.empty() ? "?" : s.texture->media_type.c_str(),
                      HumanBytes(s.texture->bytes.size()).c_str());
        }
        for (const amrg::EncodedTexture& t : s.extra_textures)
          std::printf("texture: %s (%s), %s\n", t.file_name.c_str(), t.media_type.empty() ? "?" : t.media_type.c_str(),
                      HumanBytes(t.bytes.size()).c_str());
        if (!s.materials.empty()) {
          std::printf("materials: %zu:", s.materials.size());
          for (const amrg::EncodedMaterial& m : s.materials) {
            const amrg::EncodedTexture* t = m.texture == amrg::kInvalidIndex ? nullptr
                                            : m.texture == 0                 ? &*s.texture
                                                                             : &s.extra_textures[m.texture - 1];
            std::printf(" %s (%s)", m.name.c_str(), t ? t->file_name.c_str() : "no texture");
          }
          std::printf("\n");
        }
        for (size_t i = 0; i < s.segments.size(); ++i) {
          const amrg::EncodedSegment& g = s.segments[i];
          const amrg::Frame& m = g.base_mesh.mesh;
          std::printf("segment %zu: frames %u..%u, base mesh %zu vertices %zu triangles %zu UVs%s, %zu nodes, "
                      "binding %s, rotations %s, track step %g\n",
                      i, g.first_frame, g.first_frame + g.frame_count - 1, m.positions.size(), m.triangles.size(),
                      m.uvs.size(), m.has_colors() ? " + colours" : "", g.graph.nodes.size(),
                      g.binding.vertices.empty() ? "derived at decode" : "stored",
                      g.tracks.rotations.empty() ? "no" : "yes", g.tracks.step);
        }
      }
      PrintChunks(chunks);
      std::printf("bytes: base mesh %s (colours ~%s of it), texture %s, binding %s, tracks %s, graph %s, "
                  "corrections %s, patches %s, headers %s, frame index %s, unknown chunks %s, framing %s; total %s, without texture %s",
                  HumanBytes(parts.base_mesh).c_str(), HumanBytes(color_bytes).c_str(), HumanBytes(parts.texture).c_str(),
                  HumanBytes(parts.binding).c_str(), HumanBytes(parts.tracks).c_str(), HumanBytes(parts.graph).c_str(),
                  HumanBytes(parts.corrections).c_str(), HumanBytes(parts.patches).c_str(), HumanBytes(parts.header).c_str(),
                  HumanBytes(parts.frame_index).c_str(), HumanBytes(parts.other).c_str(), HumanBytes(parts.framing).c_str(),
                  HumanBytes(bytes.size()).c_str(), HumanBytes(parts.total_without_texture(bytes.size())).c_str());
      if (sequence.ok() && sequence->source_bytes > 0) {
        std::printf(" (ratio %.1f : 1 against %s of input)", static_cast<double>(sequence->source_bytes) /
                                                               parts.total_without_texture(bytes.size()),
                    HumanBytes(sequence->source_bytes).c_str());
      }
      std::printf("\n");
    }
    std::fflush(stdout);
    return sequence.ok() ? amrg::Status::Ok() : sequence.status();
  });
}

// Test fixtures for the container and part-coder tests: a tube with a UV
// seam and per-vertex colours, smooth synthetic node tracks, and a small
// complete EncodedSequence in canonical form.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "amrg/container.h"
#include "amrg/mesh.h"

namespace amrg::testing {

// An open tube along z: `around` × `along` vertices; UVs wrap around once,
// so the seam column has two UVs per vertex (around+1 UV columns).
// Colours vary smoothly along the tube.
inline Frame MakeSeamTube(int around, int along, double radius = 0.3, double length = 1.0) {
  Frame f;
  for (int j = 0; j < along; ++j) {
    for (int i = 0; i < around; ++i) {
      const double a = 2.0 * M_PI * i / around;
      f.positions.emplace_back(radius * std::cos(a), radius * std::sin(a), length * j / (along - 1));
      f.colors.push_back(Rgb8{static_cast<uint8_t>(20 + 200 * j / (along - 1)),
                              static_cast<uint8_t>(255 * i / around), static_cast<uint8_t>((i * 37 + j * 11) % 256)});
    }
    for (int i = 0; i <= around; ++i) f.uvs.emplace_back(static_cast<double>(i) / around, static_cast<double>(j) / (along - 1));
  }
  auto v = [around](int i, int j) { return static_cast<uint32_t>(j * around + (i % around)); };
  auto t = [around](int i, int j) { return static_cast<uint32_t>(j * (around + 1) + i); };
  for (int j = 0; j + 1 < along; ++j) {
    for (int i = 0; i < around; ++i) {
      f.triangles.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
      f.uv_triangles.push_back({t(i, j), t(i + 1, j), t(i + 1, j + 1)});
      f.triangles.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
      f.uv_triangles.push_back({t(i, j), t(i + 1, j + 1), t(i, j + 1)});
    }
  }
  return f;
}

// Smooth trajectories of `nodes` nodes over `frames` frames: a chain of
// nodes on a swinging, walking articulated figure (each node = its parent's
// position + a rotating offset), plus optional rotations and a few
// "predicted" statuses.
inline NodeTracks MakeSmoothTracks(uint32_t nodes, uint32_t frames, bool rotations, uint32_t seed = 7,
                                   double noise = 0.0) {
  NodeTracks tr;
  tr.node_count = nodes;
  tr.frame_count = frames;
  tr.step = DefaultTrackStep(2.0);  // a figure about 2 units across
  tr.positions.resize(static_cast<size_t>(nodes) * frames);
  tr.status.assign(static_cast<size_t>(nodes) * frames, TrackStatus::kMatched);
  if (rotations) tr.rotations.resize(static_cast<size_t>(nodes) * frames);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<Vec3> offset(nodes);
  std::vector<double> phase(nodes), amp(nodes);
  std::vector<uint32_t> parent(nodes);
  for (uint32_t n = 0; n < nodes; ++n) {
    parent[n] = n == 0 ? 0 : static_cast<uint32_t>(rng() % n);
    offset[n] = Vec3(u(rng), u(rng), u(rng)) * 0.15;
    phase[n] = u(rng) * M_PI;
    amp[n] = 0.3 + 0.3 * std::fabs(u(rng));
  }
  for (uint32_t t = 0; t < frames; ++t) {
    const double time = t / 30.0;
    for (uint32_t n = 0; n < nodes; ++n) {
      Vec3 p;
      if (n == 0) {
        p = Vec3(0.4 * time, 1.0 + 0.02 * std::sin(2 * M_PI * 2 * time), 0.0);
      } else {
        const double angle = amp[n] * std::sin(2 * M_PI * 1.0 * time + phase[n]);
        const Eigen::AngleAxisd rot(angle, Vec3(0, 0, 1));
        p = tr.positions[tr.index(t, parent[n])] + rot * offset[n];
      }
      if (noise > 0) p += Vec3(gauss(rng), gauss(rng), gauss(rng)) * noise;
      tr.positions[tr.index(t, n)] = p;
      if (rotations) {
        const Eigen::Quaterniond q(Eigen::AngleAxisd(amp[n] * std::sin(2 * M_PI * time + phase[n]) + phase[n],
                                                     Vec3(std::cos(phase[n]), std::sin(phase[n]), 0.5).normalized()));
        tr.rotations[tr.index(t, n)] = q;
      }
    }
  }
  // A node that loses its match for a few frames.
  if (nodes > 2) {
    for (uint32_t t = 1; t < std::min<uint32_t>(frames, 4); ++t) tr.status[tr.index(t, 2)] = TrackStatus::kPredicted;
  }
  return tr;
}

// A complete small sequence in canonical form (canonical base meshes,
// quantised tracks): two segments (3 + 2 frames), texture, frame names,
// graph, binding, one extra chunk per scope.
inline EncodedSequence MakeTestSequence(bool with_extras = true) {
  EncodedSequence s;
  s.frame_count = 5;
  s.fps = 25.0;
  for (int i = 0; i < 5; ++i) s.frame_names.push_back("frame_000" + std::to_string(i) + ".obj");
  s.source_bytes = 123456789;
  s.encoder = "amrg test";
  s.texture = EncodedTexture{"tex.png", "image/png", std::string("\x89PNG\r\n\x1a\nnot really a png", 24)};
  if (with_extras) s.extra_chunks.push_back(ExtraChunk{"xMET", "sequence-level extension"});
  const uint32_t firsts[2] = {0, 3}, counts[2] = {3, 2};
  for (int k = 0; k < 2; ++k) {
    EncodedSegment g;
    g.first_frame = firsts[k];
    g.frame_count = counts[k];
    auto base = EncodeBaseMeshCanonical(MakeSeamTube(8 + k, 5));
    EXPECT_TRUE(base.ok()) << base.status().message();
    g.base_mesh = std::move(base).value();
    const uint32_t nodes = 6;
    for (uint32_t n = 0; n < nodes; ++n) {
      GraphNode node;
      node.level = static_cast<uint8_t>(n == 0 ? 0 : (n < 3 ? 1 : 2));
      node.interval = n == 0 ? 0 : (n < 3 ? n - 1 : n - 3);
      node.parent = n == 0 ? kInvalidIndex : (n < 3 ? 0 : 1 + (n % 2));
      if (n >= 4) node.lower_neighbors = {n - 1};
      g.graph.nodes.push_back(node);
    }
    const size_t nv = g.base_mesh.mesh.positions.size();
    g.graph.vertex_node.resize(nv);
    g.binding.weight_one = 1023;
    g.binding.vertices.resize(nv);
    for (size_t v = 0; v < nv; ++v) {
      const double z = g.base_mesh.mesh.positions[v].z();
      const uint32_t a = std::min<uint32_t>(nodes - 2, static_cast<uint32_t>(z * (nodes - 1)));
      g.graph.vertex_node[v] = a;
      const uint16_t w = static_cast<uint16_t>(std::clamp(std::lround(1023 * (1.0 - (z * (nodes - 1) - a))), 1L, 1023L));
      g.binding.vertices[v][0] = {a, w};
      if (w < 1023) g.binding.vertices[v][1] = {a + 1, static_cast<uint16_t>(1023 - w)};
    }
    auto tracks = QuantizeTracks(MakeSmoothTracks(nodes, counts[k], /*rotations=*/k == 0, 11 + k));
    EXPECT_TRUE(tracks.ok()) << tracks.status().message();
    g.tracks = std::move(tracks).value();
    if (with_extras) g.extra_chunks.push_back(ExtraChunk{"xRES", std::string("residuals\0\x01\x02", 12)});
    s.segments.push_back(std::move(g));
  }
  return s;
}

// Largest absolute coordinate difference.
inline double MaxAbsDiff(const Vec3& a, const Vec3& b) { return (a - b).cwiseAbs().maxCoeff(); }

}  // namespace amrg::testing

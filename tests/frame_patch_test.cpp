// Local patches of remeshed frames (format 1.8 PTCH, 1.9 PTCA; frame_patch.h): the
// decoder's rule, the payload's round trip and damage, the encoder's search,
// and the encoder end to end.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/frame_patch.h"
#include "amrg/gltf.h"
#include "amrg/io.h"
#include "amrg/metrics.h"
#include "amrg/surface_distance.h"
#include "synth_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {

// A unit square in z = 0 as a 4 × 4 grid of vertices (18 triangles), with
// per-corner UVs, colours and two materials when asked.
Frame Grid(double z = 0, bool attributes = true) {
  Frame f;
  constexpr int n = 4;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      f.positions.push_back(Vec3(i / double(n - 1), j / double(n - 1), z));
      if (attributes) f.colors.push_back(Rgb8{uint8_t(10 * i), uint8_t(10 * j), 7});
      if (attributes) f.uvs.push_back(Vec2(i / double(n - 1), j / double(n - 1)));
    }
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const uint32_t a = j * n + i, b = a + 1, c = a + n, d = c + 1;
      f.triangles.push_back({a, b, d});
      f.triangles.push_back({a, d, c});
    }
  if (attributes) {
    f.uv_triangles = f.triangles;
    for (size_t t = 0; t < f.triangles.size(); ++t) f.triangle_materials.push_back(t % 2);
  }
  return f;
}

// ApplyFramePatch: the removed triangles go with their corner UVs and
// materials, the vertices no triangle keeps go, and the patch mesh comes
// after, its indices, UVs, colours and materials shifted; out-of-range
// removals and mismatched attributes are refused.
TEST(FramePatch, ApplyRemovesTrianglesDropsUnusedVerticesAndAppendsThePatch) {
  const Frame grid = Grid();
  FramePatch patch;
  patch.frame = 3;
  patch.removed = {0, 1};  // both triangles of the corner cell: vertex 0 is left unused
  Frame& add = patch.mesh.mesh;
  add.positions = {Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(0, 1, 1)};
  add.colors = {Rgb8{1, 2, 3}, Rgb8{4, 5, 6}, Rgb8{7, 8, 9}};
  add.triangles = {{0, 1, 2}};
  add.uvs = {Vec2(0.5, 0.5), Vec2(0.25, 0.25)};
  add.uv_triangles = {{0, 1, 1}};
  add.triangle_materials = {1};
  Frame out = grid;
  ASSERT_TRUE(ApplyFramePatch(patch, out).ok());
  ASSERT_EQ(out.triangles.size(), grid.triangles.size() - 2 + 1);
  ASSERT_EQ(out.positions.size(), grid.positions.size() - 1 + 3) << "vertex 0 dropped, three added";
  ASSERT_EQ(out.colors.size(), out.positions.size());
  ASSERT_EQ(out.uv_triangles.size(), out.triangles.size());
  ASSERT_EQ(out.triangle_materials.size(), out.triangles.size());
  // Kept triangles: the same corners (positions), UVs and materials, in order.
  for (size_t f = 2; f < grid.triangles.size(); ++f) {
    const size_t g = f - 2;
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(out.positions[out.triangles[g][c]], grid.positions[grid.triangles[f][c]]) << f;
      EXPECT_EQ(out.colors[out.triangles[g][c]], grid.colors[grid.triangles[f][c]]) << f;
      EXPECT_EQ(out.uvs[out.uv_triangles[g][c]], grid.uvs[grid.uv_triangles[f][c]]) << f;
    }
    EXPECT_EQ(out.triangle_materials[g], grid.triangle_materials[f]);
  }
  const size_t last = out.triangles.size() - 1;
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(out.positions[out.triangles[last][c]], add.positions[add.triangles[0][c]]);
    EXPECT_EQ(out.colors[out.triangles[last][c]], add.colors[add.triangles[0][c]]);
    EXPECT_EQ(out.uvs[out.uv_triangles[last][c]], add.uvs[add.uv_triangles[0][c]]);
  }
  EXPECT_EQ(out.triangle_materials[last], 1u);
  for (const Triangle& t : out.triangles)
    for (uint32_t v : t) ASSERT_LT(v, out.positions.size());

  FramePatch beyond = patch;
  beyond.removed = {static_cast<uint32_t>(grid.triangles.size())};
  Frame copy = grid;
  EXPECT_FALSE(ApplyFramePatch(beyond, copy).ok()) << "a removal past the frame's triangles";
  FramePatch bare = patch;
  bare.mesh.mesh.colors.clear();
  copy = grid;
  EXPECT_FALSE(ApplyFramePatch(bare, copy).ok()) << "a patch mesh without the frame's colours";
}

// A patch mesh as the encoder makes one (Draco, canonical).
FramePatch MakePatch(uint32_t frame, std::vector<uint32_t> removed, bool attributes) {
  FramePatch p;
  p.frame = frame;
  p.removed = std::move(removed);
  BaseMeshOptions options;
  options.position_bits = 10;
  auto mesh = EncodeBaseMeshCanonical(Grid(1, attributes), options);
  EXPECT_TRUE(mesh.ok()) << mesh.status().ToString();
  if (mesh.ok()) p.mesh = std::move(mesh).value();
  return p;
}

// A strip of `count` triangles, each sharing an edge with the next.
std::vector<Triangle> Strip(uint32_t count) {
  std::vector<Triangle> strip;
  for (uint32_t f = 0; f < count; ++f) strip.push_back(f % 2 ? Triangle{f + 1, f, f + 2} : Triangle{f, f + 1, f + 2});
  return strip;
}

// Both payloads (PTCH, 1.8; PTCA, 1.9) round-trip; every truncation, a
// frame or removed triangle out of range, no patch, a patch that does
// nothing, and a patch mesh without the segment's attributes are refused.
TEST(FramePatch, PayloadRoundTripsAndDamageIsRefused) {
  std::vector<FramePatch> patches = {MakePatch(1, {0, 5, 6}, true), MakePatch(4, {}, true)};
  FramePatch remove_only;
  remove_only.frame = 6;
  remove_only.removed = {17};
  patches.push_back(remove_only);
  const std::vector<Triangle> base = Strip(18), coarse = Strip(17);
  PatchedSegmentShape shape;
  shape.frame_count = 7;
  shape.base_triangles = &base;
  shape.uvs = shape.colors = true;
  for (PatchCoding coding : {PatchCoding::kGaps, PatchCoding::kContexts}) {
    SCOPED_TRACE(coding == PatchCoding::kGaps ? "PTCH" : "PTCA");
    std::vector<size_t> shares;
    auto payload = EncodeFramePatches(patches, shape, coding, &shares);
    ASSERT_TRUE(payload.ok()) << payload.status().ToString();
    auto back = DecodeFramePatches(*payload, 100, shape, coding);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ASSERT_EQ(back->size(), patches.size());
    ASSERT_EQ(shares.size(), patches.size());
    size_t sum = 0;
    for (size_t i = 0; i < patches.size(); ++i) {
      EXPECT_EQ((*back)[i].frame, patches[i].frame);
      EXPECT_EQ((*back)[i].removed, patches[i].removed);
      EXPECT_EQ((*back)[i].mesh.bytes, patches[i].mesh.bytes);
      EXPECT_EQ((*back)[i].mesh.mesh.positions, patches[i].mesh.mesh.positions);
      EXPECT_EQ((*back)[i].mesh.mesh.triangles, patches[i].mesh.mesh.triangles);
      EXPECT_GT(shares[i], 0u);
      if (coding == PatchCoding::kGaps) {
        EXPECT_EQ(shares[i], FramePatchBytes(patches[i])) << "PTCH's own bytes";
      }
      sum += shares[i];
    }
    if (coding == PatchCoding::kGaps) {
      EXPECT_EQ(sum + 1, payload->size()) << "the patches' bytes and the count";
    } else {
      EXPECT_NEAR(static_cast<double>(sum), static_cast<double>(payload->size()), 4.0) << "shares of the stream";
    }

    for (size_t n = 0; n < payload->size(); ++n)
      EXPECT_FALSE(DecodeFramePatches(payload->substr(0, n), 100, shape, coding).ok()) << "truncated to " << n;
    PatchedSegmentShape fewer = shape;
    fewer.frame_count = 6;
    EXPECT_FALSE(DecodeFramePatches(*payload, 100, fewer, coding).ok()) << "frame 6 of 6";
    PatchedSegmentShape plain = shape;
    plain.uvs = plain.colors = false;
    EXPECT_FALSE(DecodeFramePatches(*payload, 100, plain, coding).ok()) << "UVs and colours the segment has not";
    EXPECT_FALSE(DecodeFramePatches(std::string(1, '\0'), 100, shape, coding).ok()) << "no patch";
    std::string trailing = *payload + std::string(1, '\0');
    EXPECT_FALSE(DecodeFramePatches(trailing, 100, shape, coding).ok()) << "a trailing byte";
    // Triangle 17 of 17: the PTCH reader refuses it; PTCA cannot name it,
    // and the writer refuses it.
    fewer = shape;
    fewer.base_triangles = &coarse;
    if (coding == PatchCoding::kGaps) {
      EXPECT_FALSE(DecodeFramePatches(*payload, 100, fewer, coding).ok());
    }
    EXPECT_FALSE(EncodeFramePatches(patches, fewer, coding).ok());
    // Frames out of order, refused by the writer.
    std::vector<FramePatch> swapped = patches;
    std::swap(swapped[0], swapped[1]);
    EXPECT_FALSE(EncodeFramePatches(swapped, shape, coding).ok());
  }
  // A patch doing nothing: PTCH with no removed triangle and no mesh; PTCA
  // with no mesh and a stream that removes nothing (that of a patch with a
  // mesh and no removed triangle).
  EXPECT_FALSE(DecodeFramePatches(std::string("\x01\x00\x00\x00\x00", 5), 100, shape, PatchCoding::kGaps).ok());
  const FramePatch adds_only = MakePatch(2, {}, true);
  auto adds = EncodeFramePatches({adds_only}, shape, PatchCoding::kContexts);
  ASSERT_TRUE(adds.ok());
  const size_t mesh_bytes = adds_only.mesh.bytes.size();
  const size_t framing = 2 + (mesh_bytes < 128 ? 1 : mesh_bytes < 16384 ? 2 : 3) + mesh_bytes + 1;
  ASSERT_LT(framing, adds->size());
  const std::string does_nothing = std::string("\x01\x02\x00\x00", 4) + adds->substr(framing);
  auto refused = DecodeFramePatches(does_nothing, 100, shape, PatchCoding::kContexts);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("neither removes nor adds"), std::string::npos) << refused.status().ToString();
}

// PTCA's removed sets cost much less than PTCH's gaps where patches are
// connected regions that persist from frame to frame: 30 patches of a
// 400-triangle strip, each removing a run of 40 that moves by 2 a frame.
TEST(FramePatch, ContextCodedRemovedSetsAreSmallerThanGaps) {
  const std::vector<Triangle> base = Strip(400);
  PatchedSegmentShape shape;
  shape.frame_count = 31;
  shape.base_triangles = &base;
  std::vector<FramePatch> patches;
  for (uint32_t t = 1; t <= 30; ++t) {
    FramePatch p;
    p.frame = t;
    for (uint32_t f = 100 + 2 * t; f < 140 + 2 * t; ++f) p.removed.push_back(f);
    patches.push_back(p);
  }
  auto gaps = EncodeFramePatches(patches, shape, PatchCoding::kGaps);
  auto contexts = EncodeFramePatches(patches, shape, PatchCoding::kContexts);
  ASSERT_TRUE(gaps.ok() && contexts.ok());
  EXPECT_LT(contexts->size() * 4, gaps->size()) << contexts->size() << " vs " << gaps->size();
  auto back = DecodeFramePatches(*contexts, 0, shape, PatchCoding::kContexts);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  for (size_t i = 0; i < patches.size(); ++i) EXPECT_EQ((*back)[i].removed, patches[i].removed);
  // Subdivided (levels 1): the same sets on the children, some of them.
  shape.subdivision_levels = 1;
  for (FramePatch& p : patches)
    for (uint32_t& f : p.removed) f = 4 * f + (f % 3);
  auto children = EncodeFramePatches(patches, shape, PatchCoding::kContexts);
  ASSERT_TRUE(children.ok());
  back = DecodeFramePatches(*children, 0, shape, PatchCoding::kContexts);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  for (size_t i = 0; i < patches.size(); ++i) EXPECT_EQ((*back)[i].removed, patches[i].removed);
}

// The encoder's search on a frame whose decoded surface is right except for
// a bump: the bump's triangles go, the input's triangles there come, and the
// patched frame is within the search distance (plus the quantisation) in
// both directions, where the unpatched one is far beyond.
TEST(FramePatch, SearchCoversWhatTheDecodedFrameMisses) {
  SynthOptions synth;
  synth.frames = 1;
  synth.triangles = 6000;
  synth.remesh = true;
  auto made = MakeFigureSequence(synth);
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  const Frame& input = (*made)[0];
  const double diagonal = BoundingBoxDiagonal(input.positions);
  // The decoded frame: the input itself with its highest vertices (the top
  // of the head) pushed out by 3 % of the diagonal.
  Frame decoded = input;
  double top = -1e30;
  for (const Vec3& p : input.positions) top = std::max(top, p.y());
  size_t moved = 0;
  for (Vec3& p : decoded.positions)
    if (p.y() > top - 0.03 * diagonal) p.y() += 0.03 * diagonal, ++moved;
  ASSERT_GT(moved, 10u);
  auto surface = SurfaceDistance::Build(input.positions, input.triangles);
  ASSERT_TRUE(surface.ok());
  EvalOptions eval;
  eval.samples = 50000;
  eval.vertices_in_hausdorff = true;
  auto before = CompareFrames(input, decoded, eval, &*surface);
  ASSERT_TRUE(before.ok());
  EXPECT_GT(before->hausdorff_pct, 2.5);
  PatchOptions options;
  options.distance = 0.002 * diagonal;
  options.quantisation = 0.001 * diagonal;
  auto built = BuildFramePatch(input, *surface, decoded, 5, options);
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  ASSERT_TRUE(built->has_value());
  const FramePatch& patch = (*built)->patch;
  EXPECT_EQ(patch.frame, 5u);
  EXPECT_GT(patch.removed.size(), 0u);
  EXPECT_LT(patch.removed.size(), decoded.triangles.size() / 4) << "only around the bump";
  EXPECT_GT(patch.mesh.mesh.triangles.size(), 0u);
  EXPECT_TRUE((*built)->proven) << "Draco keeps every added triangle of this smooth bump";
  Frame patched = decoded;
  ASSERT_TRUE(ApplyFramePatch(patch, patched).ok());
  auto after = CompareFrames(input, patched, eval, &*surface);
  ASSERT_TRUE(after.ok());
  const double proven = 100.0 * std::max(options.distance, options.quantisation) / diagonal;
  EXPECT_LE(after->hausdorff_pct, proven);
  EXPECT_LE((*built)->largest_measured, std::max(options.distance, options.quantisation));
  // The proof agrees: the patched frame is within max(distance,
  // quantisation) of the input, both ways.
  auto proof = ProveFrameDistance(input, *surface, patched, std::max(options.distance, options.quantisation));
  ASSERT_TRUE(proof.ok());
  EXPECT_TRUE(proof->within);
  // The caller's proof of the decoded frame stands for the search's first
  // step: the same patch.
  const ProvenTriangles decoded_proof =
      ProveTrianglesWithin(decoded.positions, decoded.triangles, *surface, options.distance);
  options.decoded_proof = &decoded_proof;
  auto again = BuildFramePatch(input, *surface, decoded, 5, options);
  ASSERT_TRUE(again.ok() && again->has_value());
  EXPECT_EQ((*again)->patch.removed, patch.removed);
  EXPECT_EQ((*again)->patch.mesh.bytes, patch.mesh.bytes);
  // So does the proof of the input against the whole decoded frame, for
  // the input triangles that leant on decoded triangles kept: the same
  // patch, and much of the input (the rest was split) is not proven again.
  auto decoded_surface = SurfaceDistance::Build(decoded.positions, decoded.triangles);
  ASSERT_TRUE(decoded_surface.ok());
  ProofOptions recorded;
  recorded.record_leant = true;
  const ProvenTriangles input_proof =
      ProveTrianglesWithin(input.positions, input.triangles, *decoded_surface, options.distance, recorded);
  std::vector<uint8_t> removed(decoded.triangles.size(), 0);
  for (uint32_t f : patch.removed) removed[f] = 1;
  size_t kept_proofs = 0;
  for (size_t f = 0; f < input.triangles.size(); ++f) kept_proofs += StillProvenOn(input_proof, input.triangles, f, removed);
  EXPECT_GT(kept_proofs, input.triangles.size() / 3);
  EXPECT_LT(kept_proofs, input.triangles.size()) << "the triangles over the bump leant on removed ones";
  options.input_proof = &input_proof;
  auto reused = BuildFramePatch(input, *surface, decoded, 5, options);
  ASSERT_TRUE(reused.ok() && reused->has_value());
  EXPECT_EQ((*reused)->patch.removed, patch.removed);
  EXPECT_EQ((*reused)->patch.mesh.bytes, patch.mesh.bytes);
  EXPECT_EQ((*reused)->largest_measured, (*built)->largest_measured);
  options.input_proof = nullptr;
  options.decoded_proof = nullptr;
  // Nothing beyond the distance: no patch.
  auto none = BuildFramePatch(input, *surface, input, 5, options);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
}

// The encoder end to end, on the remeshed figure at a bound its base mesh's
// chords miss: with patches one tracked segment holds the frames in fewer
// bytes than the restarts take; every decoded frame is within the bound
// (100k samples, every vertex, centroid and edge midpoint); the file reads
// back and writes byte for byte; a reader that does not know the patches'
// chunk (PTCA before 1.9, PTCH before 1.8: skipped as unknown) decodes the
// corrected frames unpatched; damage to it is refused naming it.
TEST(LocalPatches, KeepTheSegmentWithinTheBoundInFewerBytes) {
  constexpr double kBound = 0.2;
  test::TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = test::WriteRemeshedFigure(5, 20000, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions patched_options, restarting;
  patched_options.max_error_pct = restarting.max_error_pct = kBound;
  patched_options.subdivision_levels = restarting.subdivision_levels = 0;
  restarting.local_patches = false;
  EncodeReport report, restart_report;
  auto bytes = EncodeToBytes(frames_dir, patched_options, &report);
  auto restarted = EncodeToBytes(frames_dir, restarting, &restart_report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  ASSERT_TRUE(restarted.ok()) << restarted.status().ToString();
  EXPECT_GT(report.patched_frames, 0u);
  EXPECT_EQ(restart_report.patched_frames, 0u);
  // The patches in one chunk per segment, PTCA or PTCH, whichever is smaller.
  EXPECT_EQ(test::CountChunks(*restarted, "PTCA") + test::CountChunks(*restarted, "PTCH"), 0u);
  ASSERT_EQ(test::CountChunks(*bytes, "PTCA") + test::CountChunks(*bytes, "PTCH"), report.segments);
  EXPECT_LT(report.segments, restart_report.segments);
  EXPECT_LT(bytes->size(), restarted->size());
  size_t patch_bytes = 0;
  for (const FrameQuality& q : report.frame_quality) patch_bytes += q.patch_bytes;
  EXPECT_GT(patch_bytes, 0u);
  EXPECT_NEAR(static_cast<double>(report.bytes_patches), static_cast<double>(patch_bytes),
              4.0 * report.segments) << "the frames' shares of the chunks";

  auto decoded = ReadContainer(*bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  auto again = WriteContainer(*decoded);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *bytes) << "written back byte for byte";
  ASSERT_TRUE(BindSegments(*decoded).ok());
  EvalOptions eval;
  eval.samples = 100000;
  eval.vertices_in_hausdorff = true;
  size_t patched_frames = 0;
  for (uint32_t t = 0; t < decoded->frame_count; ++t) {
    auto frame = DecodeFrame(*decoded, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    auto error = CompareFrames((*seq)[t], *frame, eval);
    ASSERT_TRUE(error.ok());
    EXPECT_LE(error->hausdorff_pct, kBound) << "frame " << t;
    for (const EncodedSegment& s : decoded->segments)
      if (t >= s.first_frame && t < s.first_frame + s.frame_count && FindFramePatch(s, t - s.first_frame)) {
        ++patched_frames;
        EXPECT_NE(frame->triangles.size(), s.CorrectedMesh().triangles.size()) << "frame " << t;
        EXPECT_GT(report.frame_quality[t].patch_bytes, 0u) << "frame " << t;
      }
  }
  EXPECT_EQ(patched_frames, report.patched_frames);
  // glTF keeps one mesh per segment: the export leaves the patches out and
  // says how far that is.
  GltfReport gltf;
  auto glb = ExportGltf(*decoded, GltfOptions{}, &gltf);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  EXPECT_EQ(gltf.patched_frames, report.patched_frames);
  EXPECT_GT(gltf.patch_error_pct, 0.0);

  // An older reader: the patches' chunk is one it does not know (renamed here).
  const std::string plain = test::WithoutFrameIndex(*bytes);
  auto chunks = ListChunks(plain);
  ASSERT_TRUE(chunks.ok());
  const ChunkInfo* ptch = nullptr;
  for (const ChunkInfo& c : *chunks)
    if (c.type == "PTCA" || c.type == "PTCH") ptch = &c;
  ASSERT_NE(ptch, nullptr);
  std::string renamed = plain;
  renamed.replace(ptch->offset, 4, "ptcx");
  renamed = test::WithChunkPayload(renamed, ListChunks(renamed)->at(ptch - &(*chunks)[0]),
                                   plain.substr(ptch->offset + 8, ptch->length));
  auto old_reader = ReadContainer(renamed);
  ASSERT_TRUE(old_reader.ok()) << old_reader.status().ToString();
  ASSERT_TRUE(BindSegments(*old_reader).ok());
  for (const EncodedSegment& s : old_reader->segments) {
    EXPECT_TRUE(s.patches.empty());
    auto frame = DecodeFrame(*old_reader, s.first_frame + s.frame_count - 1, ReconstructMethod::kSkin);
    ASSERT_TRUE(frame.ok());
    EXPECT_EQ(frame->triangles.size(), s.CorrectedMesh().triangles.size()) << "unpatched";
  }
  // Damage: truncations of the payload and a removed triangle past the mesh.
  const std::string payload = plain.substr(ptch->offset + 8, ptch->length);
  for (size_t n : {size_t{0}, size_t{1}, size_t{3}, payload.size() / 2, payload.size() - 1}) {
    auto read = ReadContainer(test::WithChunkPayload(plain, *ptch, payload.substr(0, n)));
    ASSERT_FALSE(read.ok()) << "truncated to " << n;
    EXPECT_NE(read.status().message().find(ptch->type), std::string::npos) << read.status().ToString();
  }
  std::printf("[ patches ] bound %.1f %%: %zu segments, %zu patched frames (%zu B of patches), %zu B; "
              "restarting instead: %zu segments, %zu B\n",
              kBound, report.segments, report.patched_frames, report.bytes_patches, bytes->size(),
              restart_report.segments, restarted->size());
}

// A tracked segment's base frame has no restart to fall back on: where its
// own base mesh's grid leaves it beyond the bound (vertices moved along the
// surface past a crease, which frame 0's normal corrections cannot bring
// back; here a 7-bit grid), it is patched like any later frame, and every
// decoded frame, the first too, is within the bound.
TEST(LocalPatches, TheBaseFrameIsPatchedWhereItsOwnGridMisses) {
  constexpr double kBound = 0.5;
  test::TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = test::WriteRemeshedFigure(3, 8000, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions options;
  options.max_error_pct = kBound;
  options.subdivision_levels = 0;
  options.base_mesh.position_bits = 7;
  EncodeReport report;
  auto bytes = EncodeToBytes(frames_dir, options, &report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto decoded = ReadContainer(*bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  ASSERT_TRUE(BindSegments(*decoded).ok());
  size_t patched_bases = 0;
  for (const EncodedSegment& s : decoded->segments) patched_bases += FindFramePatch(s, 0) != nullptr;
  EXPECT_GT(patched_bases, 0u) << "the 7-bit grid leaves a base frame beyond the bound";
  EvalOptions eval;
  eval.samples = 100000;
  eval.vertices_in_hausdorff = true;
  for (uint32_t t = 0; t < decoded->frame_count; ++t) {
    EXPECT_TRUE(report.frame_quality[t].proven && report.frame_quality[t].within_bound) << "frame " << t;
    auto frame = DecodeFrame(*decoded, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    auto error = CompareFrames((*seq)[t], *frame, eval);
    ASSERT_TRUE(error.ok());
    EXPECT_LE(error->hausdorff_pct, kBound) << "frame " << t;
  }
  EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();
}

}  // namespace
}  // namespace amrg

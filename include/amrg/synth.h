// The project's own test sequence: an articulated figure (torso, head, two
// arms, two legs; about 1.7 units tall, Y up, facing +Z) that walks forward
// with arms swinging and legs stepping. README, tests, benches and the demo
// use it so that none of them depends on files from outside.
//
// Construction. The body is an implicit surface: the smooth union (polynomial
// smooth minimum, blend radius 0.03) of tapered capsules and ellipsoids, each
// attached to one of the 13 bones of a skeleton. It is polygonised by marching
// tetrahedra (6 Kuhn tetrahedra per grid cube), which yields a closed,
// 2-manifold, consistently oriented mesh (outward normals, counter-clockwise
// seen from outside); vertices are then projected onto the surface by a
// damped Newton step, and components other than the largest are dropped.
//
//  - Consistent mode (default): the rest pose is polygonised once, every frame
//    is that mesh moved by linear blend skinning with smooth bone weights.
//    Vertex i is the same body point in every frame (tracking ground truth).
//  - Remesh mode: every frame is polygonised anew from the posed implicit
//    surface with a per-frame random sub-voxel grid offset, so the vertex
//    count and connectivity change every frame, like a capture rig.
//  - Contact: the left hand moves in to touch the left hip (fully from 40 % to
//    60 % of the sequence, smooth ramps over the 10 % before and after). In
//    remesh mode the surfaces merge there (a topology change: genus 0 → 1);
//    in consistent mode the hand slightly penetrates the hip.
//  - Texture: box-projected UVs in the rest pose (six tiles, one per axis
//    direction), per corner; the image is procedural (body-part colours and a
//    5 cm checker, grid lines every 10 cm). UVs follow the body in remesh
//    mode too (computed from each vertex's rest-pose position).
//  - Materials (--materials N): each triangle takes the material of its first
//    corner's body part; material k's texture is the figure's, tinted with
//    its own hue.
//  - Vertex colours: the same body-part colours and a 3D checker, per vertex.
//  - Pieces (`pieces`): the figure exported the way game characters come, as
//    many unwelded open pieces: the body cut by bone and by band along the
//    bone (thirds, and beyond the bone's end: hands, toes; about 50 pieces),
//    each with its own copies of its seam vertices; the seam copies of two
//    pieces in three are pushed 0.8-4 mm along the normal, in or out, so those
//    seams nearly touch instead of coinciding. Plus `decorations` small
//    pieces: buttons/eyes (octahedra of 6-12 mm, 1-4 mm off the surface;
//    every tenth 2 cm off, beyond the bridge gap) and, in consistent mode,
//    feathers (3-5 cm fins whose base duplicates a body edge exactly, so
//    that edge is non-manifold once welded). Decorations follow their host
//    point (its skin weights; remesh mode: its bone). Per-vertex truth:
//    vertex_piece. rest_mesh() stays the one-piece rest mesh.
//
// Everything is deterministic from the options (same options → identical
// frames, bit for bit; no dependence on thread count).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "amrg/io.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

// The figure's bones. Values index FigureTruth arrays.
enum class FigureBone : uint8_t {
  kPelvis = 0,   // root: hips, moves the whole body
  kSpine,        // abdomen, chest and shoulders
  kHead,         // neck and head
  kUpperArmL,
  kForearmL,     // forearm and (mitten) hand
  kUpperArmR,
  kForearmR,
  kThighL,
  kShinL,
  kFootL,
  kThighR,
  kShinR,
  kFootR,
};
constexpr int kFigureBoneCount = 13;
const char* FigureBoneName(FigureBone bone);
// Parent in the skeleton; kPelvis is its own parent (the root).
FigureBone FigureBoneParent(FigureBone bone);

struct SynthOptions {
  int frames = 60;
  // Target triangle count of frame 0, in [2000, 2e7]; sets the grid spacing
  // h (frame 0 lands within a few percent of it). In remesh mode later
  // frames vary around it. Parts thinner than 0.9 h are thickened to 0.9 h
  // so that coarse figures keep every limb (no effect from ~12000 up).
  size_t triangles = 20000;
  bool remesh = false;
  bool contact = false;
  bool texture = false;        // per-corner UVs + texture image
  bool vertex_colors = false;  // per-vertex colours
  double fps = 25.0;
  uint64_t seed = 1;       // gait variation, phase and remesh grid offsets
  int texture_size = 1024; // square texture image, pixels
  bool pieces = false;     // export as many unwelded pieces (see above)
  int decorations = 44;    // small pieces with `pieces`, in [0, 1000]
  // 1: one material (kFigureMaterial, kFigureTextureFile). 2..13 (needs
  // texture): that many materials by body part, head to feet
  // (FigureMaterialName(k), each its own tinted texture FigureTextureFile(k)),
  // in Frame::materials / triangle_materials.
  int materials = 1;
};

// Ground truth of one frame, in world coordinates.
struct FigureTruth {
  std::array<Vec3, kFigureBoneCount> bone_head;  // joint at the start of each bone
  std::array<Vec3, kFigureBoneCount> bone_tail;  // end of each bone
  Vec3 hand_left = Vec3::Zero();    // centre of the left hand
  Vec3 hand_right = Vec3::Zero();
  Vec3 hip_left = Vec3::Zero();     // the point of the left hip the hand touches
  double contact = 0.0;             // 0 = free, 1 = hand on hip (ramps between)
  // Per vertex of the frame: the bone it follows (largest skinning weight in
  // consistent mode; the nearest body part in remesh mode).
  std::vector<FigureBone> vertex_bone;
  // Per vertex, with SynthOptions::pieces: the piece it belongs to (body
  // pieces first, then decorations in order); empty otherwise.
  std::vector<uint32_t> vertex_piece;
};

struct FigureFrame {
  Frame frame;
  FigureTruth truth;
};

// Prepared generator: the rest-pose mesh, skinning weights and grid spacing
// are computed once by Create(); MakeFrame(t) is then cheap and independent
// for every t (frames can be made in any order, or in parallel).
class FigureGenerator {
 public:
  static StatusOr<FigureGenerator> Create(const SynthOptions& options);
  ~FigureGenerator();
  FigureGenerator(FigureGenerator&&) noexcept;
  FigureGenerator& operator=(FigureGenerator&&) noexcept;

  // Frame t in [0, options.frames).
  StatusOr<FigureFrame> MakeFrame(int t) const;

  // Writes the texture image of `material` (0..options.materials-1; PNG
  // through OpenImageIO, atomically).
  Status WriteTexture(const std::string& path, int material = 0) const;

  const SynthOptions& options() const;
  double grid_spacing() const;
  // The rest pose, polygonised (consistent mode: the connectivity of every
  // frame). Empty in remesh mode.
  const Frame& rest_mesh() const;

 private:
  struct Impl;
  explicit FigureGenerator(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// One-off conveniences. MakeFigureFrame re-prepares the generator on every
// call: for many frames use FigureGenerator.
StatusOr<FigureFrame> MakeFigureFrame(const SynthOptions& options, int t);
StatusOr<std::vector<Frame>> MakeFigureSequence(const SynthOptions& options);

// File name of the texture image and MTL that amrg-synth writes next to the
// frames, and the material name used in the OBJs.
constexpr const char* kFigureTextureFile = "figure_texture.png";
constexpr const char* kFigureMtlFile = "figure.mtl";
constexpr const char* kFigureMaterial = "figure";
// With SynthOptions::materials > 1: material k's name and texture file.
std::string FigureMaterialName(int material);
std::string FigureTextureFile(int material);

// What goes beside the frames of a textured figure, into `dir`: every
// material's texture, and for OBJ frames (writer->format) the MTL, with
// `writer` set to reference it. Nothing without options().texture.
Status WriteFigureMaterials(const FigureGenerator& generator, const std::string& dir, WriteOptions* writer);

}  // namespace amrg

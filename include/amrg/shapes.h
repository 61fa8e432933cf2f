// Procedural test shapes with known Reeb-graph properties (paper §3.2).
// Closed, manifold, outward-oriented triangle meshes; deterministic.
#pragma once

#include <cstdint>

#include "amrg/mesh.h"

namespace amrg {

// Unit cube with `cells` x `cells` quads per face, each vertex moved by a
// smooth deformation of relative size `deformation` plus a seeded jitter of
// `jitter` x cell size (the paper's "slightly deformed cube").
Frame MakeCube(int cells, double deformation = 0.02, double jitter = 0.1, uint32_t seed = 1);

// Capped cylinder along z: radius, length, `around` segments, `along` rings.
Frame MakeCylinder(double radius, double length, int around, int along);

// Icosphere of radius 1 with `subdivisions` loop-style splits (20·4^s faces).
Frame MakeIcosphere(int subdivisions);

// A star-shaped figure: a body with five long appendages (head up, two arms
// held out and up, two legs down), as an icosphere displaced radially.
Frame MakeStarFigure(int subdivisions);

// Rigid motion + uniform scale of every position.
void TransformPositions(Frame& frame, const Mat3& rotation, const Vec3& translation, double scale);

}  // namespace amrg

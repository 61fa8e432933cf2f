// The articulated test figure: implicit body, marching tetrahedra, skinning.
// See include/amrg/synth.h for the contract.
#include "amrg/synth.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <unordered_map>
#include <utility>

#include "amrg/io.h"
#include "amrg/texture.h"

namespace amrg {
namespace {

using Quat = Eigen::Quaterniond;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kBlend = 0.03;         // smooth-union blend radius
constexpr double kSkinFalloff = 0.015;  // skinning weight falloff (distance)
constexpr int kMaxInfluences = 4;

// ---------------------------------------------------------------- random

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
// Uniform in [0, 1) from (seed, stream, index); platform independent.
double Uniform(uint64_t seed, uint64_t stream, uint64_t index) {
  const uint64_t h = SplitMix64(SplitMix64(seed ^ (stream * 0xD1B54A32D192ED03ull)) + index);
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// Polynomial smooth minimum (blend radius k); exact min beyond k.
double SmoothMin(double a, double b) {
  const double h = std::max(kBlend - std::abs(a - b), 0.0) / kBlend;
  return std::min(a, b) - h * h * kBlend * 0.25;
}

// ---------------------------------------------------------------- skeleton

constexpr int B(FigureBone b) { return static_cast<int>(b); }

struct BoneDef {
  FigureBone parent;
  Vec3 head;
  Vec3 tail;
};

struct Rigid {
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
  Vec3 Apply(const Vec3& p) const { return R * p + t; }
  Vec3 ApplyInverse(const Vec3& p) const { return R.transpose() * (p - t); }
};
using Pose = std::array<Rigid, kFigureBoneCount>;

// Rest pose (A-pose, arms 50 degrees from vertical), figure facing +Z, its
// left side at +X.
struct Skeleton {
  std::array<BoneDef, kFigureBoneCount> bones;
  Vec3 hand_centre_l, hand_centre_r;   // rest positions
  Vec3 hip_contact_l;                  // rest position of the left hip point
  Vec3 arm_dir_l, arm_dir_r;           // rest direction of the arms
};

const Skeleton& RestSkeleton() {
  static const Skeleton skel = [] {
    Skeleton s;
    const double abd = 50.0 * kDeg;
    const Vec3 dl(std::sin(abd), -std::cos(abd), 0.0);
    const Vec3 dr(-dl.x(), dl.y(), 0.0);
    const Vec3 sl(0.19, 1.38, 0.0), sr(-0.19, 1.38, 0.0);
    const Vec3 el = sl + 0.28 * dl, er = sr + 0.28 * dr;
    const Vec3 wl = el + 0.24 * dl, wr = er + 0.24 * dr;
    using FB = FigureBone;
    s.bones[B(FB::kPelvis)] = {FB::kPelvis, Vec3(0, 0.95, 0), Vec3(0, 1.0, 0)};
    s.bones[B(FB::kSpine)] = {FB::kPelvis, Vec3(0, 1.0, 0), Vec3(0, 1.40, 0)};
    s.bones[B(FB::kHead)] = {FB::kSpine, Vec3(0, 1.42, 0), Vec3(0, 1.70, 0)};
    s.bones[B(FB::kUpperArmL)] = {FB::kSpine, sl, el};
    s.bones[B(FB::kForearmL)] = {FB::kUpperArmL, el, wl};
    s.bones[B(FB::kUpperArmR)] = {FB::kSpine, sr, er};
    s.bones[B(FB::kForearmR)] = {FB::kUpperArmR, er, wr};
    for (int side = 0; side < 2; ++side) {
      const double x = side == 0 ? 1.0 : -1.0;
      const int thigh = side == 0 ? B(FB::kThighL) : B(FB::kThighR);
      const Vec3 hip(0.10 * x, 0.90, 0.0), knee(0.11 * x, 0.50, 0.0),
          ankle(0.115 * x, 0.09, -0.01), toe(0.115 * x, 0.03, 0.14);
      s.bones[thigh] = {FB::kPelvis, hip, knee};
      s.bones[thigh + 1] = {static_cast<FB>(thigh), knee, ankle};
      s.bones[thigh + 2] = {static_cast<FB>(thigh + 1), ankle, toe};
    }
    s.hand_centre_l = wl + 0.035 * dl;
    s.hand_centre_r = wr + 0.035 * dr;
    s.hip_contact_l = Vec3(0.205, 0.93, 0.0);
    s.arm_dir_l = dl;
    s.arm_dir_r = dr;
    return s;
  }();
  return skel;
}

// ---------------------------------------------------------------- body parts

// A tapered capsule (segment a-b, radius ra..rb) or an ellipsoid (centre a,
// radii `radii`), in rest coordinates, attached to one bone. `scale` (>= 1
// per axis) flattens a capsule's cross-section along rest axes.
struct Primitive {
  int bone;
  bool ellipsoid;
  Vec3 a, b;
  double ra, rb;
  Vec3 scale;
  Vec3 radii;
  double bound_radius;  // the part lies within this distance of segment a-b

  // `min_radius` thickens parts thinner than the grid can resolve, so that
  // a coarse polygonisation keeps every limb.
  double Distance(const Vec3& p, double min_radius) const {
    if (ellipsoid) {
      const Vec3 r = radii.cwiseMax(Vec3::Constant(min_radius));
      const Vec3 q = (p - a).cwiseQuotient(r);
      return (q.norm() - 1.0) * r.minCoeff();
    }
    const Vec3 ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    const Vec3 q = (p - (a + t * ab)).cwiseProduct(scale);
    return q.norm() - std::max(ra + t * (rb - ra), min_radius);
  }
};

Primitive Capsule(FigureBone bone, const Vec3& a, const Vec3& b, double ra, double rb,
                  const Vec3& scale = Vec3::Ones()) {
  return Primitive{B(bone), false, a, b, ra, rb, scale, Vec3::Ones(), std::max(ra, rb)};
}
Primitive Ellipsoid(FigureBone bone, const Vec3& c, const Vec3& radii) {
  return Primitive{B(bone), true, c, c, 0, 0, Vec3::Ones(), radii, radii.maxCoeff()};
}

const std::vector<Primitive>& BodyParts() {
  static const std::vector<Primitive> parts = [] {
    using FB = FigureBone;
    const Skeleton& s = RestSkeleton();
    std::vector<Primitive> p;
    p.push_back(Capsule(FB::kPelvis, Vec3(-0.08, 0.94, 0), Vec3(0.08, 0.94, 0), 0.125, 0.125,
                        Vec3(1, 1, 1.3)));
    p.push_back(Capsule(FB::kSpine, Vec3(0, 0.97, 0), Vec3(0, 1.30, 0), 0.115, 0.135,
                        Vec3(1, 1, 1.35)));
    p.push_back(Capsule(FB::kSpine, Vec3(-0.15, 1.355, 0), Vec3(0.15, 1.355, 0), 0.075, 0.075,
                        Vec3(1, 1, 1.25)));
    p.push_back(Capsule(FB::kHead, Vec3(0, 1.38, 0), Vec3(0, 1.52, -0.005), 0.048, 0.048));
    p.push_back(Ellipsoid(FB::kHead, Vec3(0, 1.60, 0.01), Vec3(0.085, 0.105, 0.095)));
    for (int side = 0; side < 2; ++side) {
      const FB ua = side == 0 ? FB::kUpperArmL : FB::kUpperArmR;
      const FB fa = side == 0 ? FB::kForearmL : FB::kForearmR;
      const Vec3 dir = side == 0 ? s.arm_dir_l : s.arm_dir_r;
      const BoneDef& u = s.bones[B(ua)];
      const BoneDef& f = s.bones[B(fa)];
      p.push_back(Capsule(ua, u.head, u.tail, 0.05, 0.04));
      p.push_back(Capsule(fa, f.head, f.tail, 0.038, 0.03));
      p.push_back(Capsule(fa, f.tail, f.tail + 0.07 * dir, 0.035, 0.035));
    }
    for (int side = 0; side < 2; ++side) {
      const FB th = side == 0 ? FB::kThighL : FB::kThighR;
      const BoneDef& t = s.bones[B(th)];
      const BoneDef& sh = s.bones[B(th) + 1];
      const BoneDef& ft = s.bones[B(th) + 2];
      p.push_back(Capsule(th, t.head, t.tail, 0.075, 0.052));
      p.push_back(Capsule(static_cast<FB>(B(th) + 1), sh.head, sh.tail, 0.05, 0.036));
      p.push_back(Capsule(static_cast<FB>(B(th) + 2), ft.head + Vec3(0, -0.01, -0.02), ft.tail,
                          0.038, 0.03));
    }
    return p;
  }();
  return parts;
}

// ---------------------------------------------------------------- animation

struct Gait {
  double freq, phase, arm_amp, hip_amp, speed, yaw_amp, knee_amp;
};

Gait MakeGait(uint64_t seed) {
  Gait g;
  g.freq = 0.85 + 0.10 * Uniform(seed, 1, 0);
  g.phase = 2.0 * kPi * Uniform(seed, 1, 1);
  g.arm_amp = (26.0 + 8.0 * Uniform(seed, 1, 2)) * kDeg;
  g.hip_amp = (22.0 + 6.0 * Uniform(seed, 1, 3)) * kDeg;
  g.speed = 0.30 + 0.10 * Uniform(seed, 1, 4);
  g.yaw_amp = (5.0 + 3.0 * Uniform(seed, 1, 5)) * kDeg;
  g.knee_amp = (32.0 + 8.0 * Uniform(seed, 1, 6)) * kDeg;
  return g;
}

Mat3 RotX(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
Mat3 RotY(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
Mat3 RotZ(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }
Mat3 RotAxis(const Vec3& axis, double a) {
  return Eigen::AngleAxisd(a, axis.normalized()).toRotationMatrix();
}

// World transform of a bone whose local rotation (about its head, in rest
// axes) is `local`, given its parent's world transform.
Rigid Child(const Rigid& parent, const Mat3& local, const Vec3& head) {
  Rigid r;
  r.R = parent.R * local;
  r.t = parent.Apply(head) - r.R * head;
  return r;
}
Rigid WithRotation(const Rigid& parent, const Mat3& world_rotation, const Vec3& head) {
  Rigid r;
  r.R = world_rotation;
  r.t = parent.Apply(head) - r.R * head;
  return r;
}

double ContactWeight(const SynthOptions& o, int t) {
  if (!o.contact || o.frames < 2) return 0.0;
  const double u = static_cast<double>(t) / (o.frames - 1);
  if (u < 0.4) return SmoothStep((u - 0.3) / 0.1);
  if (u <= 0.6) return 1.0;
  return SmoothStep((0.7 - u) / 0.1);
}

struct PoseResult {
  Pose pose;
  double contact = 0;
  Vec3 hip_target;  // world position of the left hip contact point
};

PoseResult ComputePose(const SynthOptions& o, const Gait& g, int frame) {
  using FB = FigureBone;
  const Skeleton& s = RestSkeleton();
  const auto& bn = s.bones;
  const double time = frame / o.fps;
  const double ph = 2.0 * kPi * g.freq * time + g.phase;
  const double sn = std::sin(ph), cs = std::cos(ph);
  PoseResult out;
  Pose& P = out.pose;

  // Root: forward walk along +Z, vertical bob, yaw and roll sway.
  const double yaw = g.yaw_amp * sn;
  Rigid root;
  root.R = RotY(yaw) * RotZ(3.0 * kDeg * sn);
  const Vec3 offset(0.0, 0.018 * std::cos(2.0 * ph) - 0.018, g.speed * time);
  root.t = bn[B(FB::kPelvis)].head + offset - root.R * bn[B(FB::kPelvis)].head;
  P[B(FB::kPelvis)] = root;

  const double lean = (4.0 + 2.0 * std::sin(2.0 * ph)) * kDeg;
  P[B(FB::kSpine)] = Child(root, RotY(-0.8 * yaw) * RotX(lean), bn[B(FB::kSpine)].head);
  P[B(FB::kHead)] = Child(P[B(FB::kSpine)],
                          RotY(0.5 * yaw) * RotX(-0.5 * lean + 3.0 * kDeg * std::sin(2 * ph + 0.5)),
                          bn[B(FB::kHead)].head);

  // Arms: swing opposite to the legs, elbows flex forward.
  for (int side = 0; side < 2; ++side) {
    const double sg = side == 0 ? 1.0 : -1.0;
    const int ua = side == 0 ? B(FB::kUpperArmL) : B(FB::kUpperArmR);
    const Vec3 dir = side == 0 ? s.arm_dir_l : s.arm_dir_r;
    const double swing = sg * g.arm_amp * sn;
    const double abd = sg * 4.0 * kDeg * (1.0 - std::cos(2.0 * ph));
    P[ua] = Child(P[B(FB::kSpine)], RotX(swing) * RotZ(abd), bn[ua].head);
    const Vec3 elbow_axis = dir.cross(Vec3::UnitZ());
    const double elbow = (15.0 + 12.5 * (1.0 - sg * sn)) * kDeg;
    P[ua + 1] = Child(P[ua], RotAxis(elbow_axis, elbow), bn[ua + 1].head);
  }
  // Legs: hip flexion, knee bent during the swing, small ankle motion.
  for (int side = 0; side < 2; ++side) {
    const double sg = side == 0 ? 1.0 : -1.0;
    const int th = side == 0 ? B(FB::kThighL) : B(FB::kThighR);
    const double hip = -sg * g.hip_amp * sn;
    const double c = 0.5 + 0.5 * sg * cs;
    const double knee = 8.0 * kDeg + g.knee_amp * c * c;
    const double ankle = 10.0 * kDeg * std::sin(ph + 1.0 + (side == 0 ? 0.0 : kPi));
    P[th] = Child(root, RotX(hip), bn[th].head);
    P[th + 1] = Child(P[th], RotX(knee), bn[th + 1].head);
    P[th + 2] = Child(P[th + 1], RotX(ankle), bn[th + 2].head);
  }

  // Contact: two-bone IK of the left arm onto the left hip, blended in.
  out.hip_target = root.Apply(s.hip_contact_l);
  out.contact = ContactWeight(o, frame);
  if (out.contact > 0.0) {
    const int ua = B(FB::kUpperArmL), fa = B(FB::kForearmL);
    const Rigid& spine = P[B(FB::kSpine)];
    const Vec3 S = spine.Apply(bn[ua].head);
    const Vec3 T = out.hip_target + 0.03 * (root.R * Vec3::UnitX());
    const Vec3 rest_ue = bn[ua].tail - bn[ua].head;
    const Vec3 rest_fh = s.hand_centre_l - bn[fa].head;
    const double l1 = rest_ue.norm(), l2 = rest_fh.norm();
    Vec3 u = T - S;
    const double d = std::clamp(u.norm(), std::abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6);
    u.normalize();
    Vec3 pole = spine.R * Vec3(1.0, 0.0, -0.5);
    pole = (pole - u * u.dot(pole)).normalized();
    const double a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    const double h = std::sqrt(std::max(l1 * l1 - a * a, 0.0));
    const Vec3 E = S + a * u + h * pole;
    const Vec3 Tc = S + d * u;  // reachable target
    const Mat3 r_ua =
        Quat::FromTwoVectors(spine.R * rest_ue, E - S).toRotationMatrix() * spine.R;
    const Mat3 r_fa = Quat::FromTwoVectors(r_ua * rest_fh, Tc - E).toRotationMatrix() * r_ua;
    const double w = out.contact;
    const Quat q_ua = Quat(P[ua].R).slerp(w, Quat(r_ua));
    P[ua] = WithRotation(spine, q_ua.toRotationMatrix(), bn[ua].head);
    const Quat q_fa = Quat(P[fa].R).slerp(w, Quat(r_fa));
    P[fa] = WithRotation(P[ua], q_fa.toRotationMatrix(), bn[fa].head);
  }
  return out;
}

Pose RestPose() {
  Pose p;
  return p;
}

// ---------------------------------------------------------------- posed field

// Thinnest part radius for grid spacing h (see Primitive::Distance).
double MinRadius(double h) { return 0.9 * h; }

struct PosedBody {
  const std::vector<Primitive>* parts;
  double min_radius;
  std::vector<Rigid> part_pose;  // per primitive: its bone's transform
  std::vector<Vec3> box_lo, box_hi;  // per primitive, world

  PosedBody(const Pose& pose, double h) : parts(&BodyParts()), min_radius(MinRadius(h)) {
    for (const Primitive& pr : *parts) {
      const Rigid& r = pose[pr.bone];
      part_pose.push_back(r);
      const Vec3 a = r.Apply(pr.a), b = r.Apply(pr.b);
      const double bound = std::max(pr.bound_radius, min_radius);
      box_lo.push_back((a.cwiseMin(b).array() - bound).matrix());
      box_hi.push_back((a.cwiseMax(b).array() + bound).matrix());
    }
  }
  size_t size() const { return parts->size(); }
  double PartDistance(size_t i, const Vec3& p) const {
    return (*parts)[i].Distance(part_pose[i].ApplyInverse(p), min_radius);
  }
  double Eval(const Vec3& p) const {
    double f = PartDistance(0, p);
    for (size_t i = 1; i < size(); ++i) f = SmoothMin(f, PartDistance(i, p));
    return f;
  }
  double EvalSubset(const Vec3& p, const std::vector<int>& subset, double far) const {
    if (subset.empty()) return far;
    double f = PartDistance(subset[0], p);
    for (size_t i = 1; i < subset.size(); ++i) f = SmoothMin(f, PartDistance(subset[i], p));
    return std::min(f, far);
  }
  void Bounds(Vec3* lo, Vec3* hi) const {
    *lo = box_lo[0];
    *hi = box_hi[0];
    for (size_t i = 1; i < size(); ++i) {
      *lo = lo->cwiseMin(box_lo[i]);
      *hi = hi->cwiseMax(box_hi[i]);
    }
  }
  // Per bone: distance to the nearest of its parts.
  std::array<double, kFigureBoneCount> BoneDistances(const Vec3& p) const {
    std::array<double, kFigureBoneCount> d;
    d.fill(std::numeric_limits<double>::infinity());
    for (size_t i = 0; i < size(); ++i) {
      const int b = (*parts)[i].bone;
      d[b] = std::min(d[b], PartDistance(i, p));
    }
    return d;
  }
};

// ---------------------------------------------------------------- marching tetrahedra

struct Polygon {
  int n;                    // 3 or 4 (a quad, as a cycle)
  std::array<std::array<int, 2>, 4> edges;  // pairs of local tet corners
};

struct TetTable {
  std::array<std::array<int, 4>, 6> tets;  // cube corner codes (bit0 x, bit1 y, bit2 z)
  std::array<std::array<std::vector<Polygon>, 16>, 6> cases;
};

Eigen::Vector3i CornerCoords(int code) {
  return Eigen::Vector3i(code & 1, (code >> 1) & 1, (code >> 2) & 1);
}
int Det(const Eigen::Vector3i& a, const Eigen::Vector3i& b, const Eigen::Vector3i& c) {
  return a.dot(b.cross(c));
}

const TetTable& Tets() {
  static const TetTable table = [] {
    TetTable t;
    std::array<int, 3> perm = {0, 1, 2};
    int n = 0;
    do {  // Kuhn triangulation: monotone paths from corner 0 to corner 7
      const int c1 = 1 << perm[0];
      const int c2 = c1 | (1 << perm[1]);
      t.tets[n++] = {0, c1, c2, 7};
    } while (std::next_permutation(perm.begin(), perm.end()));
    for (int ti = 0; ti < 6; ++ti) {
      std::array<Eigen::Vector3i, 4> p;
      for (int c = 0; c < 4; ++c) p[c] = CornerCoords(t.tets[ti][c]);
      for (int mask = 1; mask < 15; ++mask) {
        std::vector<int> in, out;
        for (int c = 0; c < 4; ++c) ((mask >> c) & 1 ? in : out).push_back(c);
        Polygon poly{};
        if (in.size() == 1 || in.size() == 3) {
          // The lone corner x and the other three; normal away from the
          // inside, i.e. away from x when x is inside, towards it otherwise.
          const int x = in.size() == 1 ? in[0] : out[0];
          std::vector<int> o = in.size() == 1 ? out : in;
          const int det = Det(p[o[0]] - p[x], p[o[1]] - p[x], p[o[2]] - p[x]);
          const bool want_positive = in.size() == 1;
          if ((det > 0) != want_positive) std::swap(o[1], o[2]);
          poly.n = 3;
          for (int k = 0; k < 3; ++k) poly.edges[k] = {x, o[k]};
        } else {
          const int i = in[0], j = in[1], k = out[0], l = out[1];
          poly.n = 4;
          poly.edges = {{{i, k}, {i, l}, {j, l}, {j, k}}};
          const Eigen::Vector3i two_i = 2 * p[i];
          const int det = Det(p[i] + p[k] - two_i, p[i] + p[l] - two_i, p[j] + p[l] - two_i);
          if (det < 0) poly.edges = {{{i, k}, {j, k}, {j, l}, {i, l}}};
        }
        t.cases[ti][mask].push_back(poly);
      }
    }
    return t;
  }();
  return table;
}

struct Grid {
  Vec3 origin;
  double h = 0;
  int nx = 0, ny = 0, nz = 0;
  size_t Index(int i, int j, int k) const {
    return (static_cast<size_t>(k) * ny + j) * nx + i;
  }
  Vec3 Point(int i, int j, int k) const { return origin + h * Vec3(i, j, k); }
};

struct RawMesh {
  std::vector<Vec3> positions;
  std::vector<Triangle> triangles;
};

// Samples the body's field on a grid of spacing h whose origin is shifted by
// `offset` (in [0, h)^3), and polygonises its zero set.
RawMesh Polygonise(const PosedBody& body, double h, const Vec3& offset) {
  const double margin = 3.0 * h + 2.0 * kBlend;
  Vec3 lo, hi;
  body.Bounds(&lo, &hi);
  Grid g;
  g.h = h;
  g.origin = (lo.array() - margin).matrix();
  g.origin = (g.origin / h).array().floor().matrix() * h + offset - Vec3::Constant(h);
  const Vec3 ext = hi.array() + margin - g.origin.array();
  g.nx = static_cast<int>(std::ceil(ext.x() / h)) + 1;
  g.ny = static_cast<int>(std::ceil(ext.y() / h)) + 1;
  g.nz = static_cast<int>(std::ceil(ext.z() / h)) + 1;

  // Field values, blockwise with the parts whose (grown) boxes reach the block.
  std::vector<double> val(static_cast<size_t>(g.nx) * g.ny * g.nz);
  constexpr int kBlock = 8;
  std::vector<int> subset;
  for (int bk = 0; bk < g.nz; bk += kBlock)
    for (int bj = 0; bj < g.ny; bj += kBlock)
      for (int bi = 0; bi < g.nx; bi += kBlock) {
        const int ei = std::min(bi + kBlock, g.nx), ej = std::min(bj + kBlock, g.ny),
                  ek = std::min(bk + kBlock, g.nz);
        const Vec3 blo = g.Point(bi, bj, bk), bhi = g.Point(ei - 1, ej - 1, ek - 1);
        subset.clear();
        for (size_t p = 0; p < body.size(); ++p) {
          if ((body.box_lo[p].array() - margin <= bhi.array()).all() &&
              (body.box_hi[p].array() + margin >= blo.array()).all())
            subset.push_back(static_cast<int>(p));
        }
        for (int k = bk; k < ek; ++k)
          for (int j = bj; j < ej; ++j)
            for (int i = bi; i < ei; ++i)
              val[g.Index(i, j, k)] = body.EvalSubset(g.Point(i, j, k), subset, margin);
      }

  const TetTable& tt = Tets();
  RawMesh mesh;
  std::unordered_map<uint64_t, uint32_t> edge_vertex;
  edge_vertex.reserve(1 << 14);
  std::array<size_t, 8> corner_index;
  std::array<double, 8> corner_value;
  auto edge_point = [&](int ci, int cj, int i, int j, int k) -> uint32_t {
    if ((ci & cj) != ci) std::swap(ci, cj);  // ci is the lower corner
    const size_t lower = g.Index(i + (ci & 1), j + ((ci >> 1) & 1), k + ((ci >> 2) & 1));
    const uint64_t key = static_cast<uint64_t>(lower) * 8 + static_cast<uint64_t>(ci ^ cj);
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double fa = corner_value[ci], fb = corner_value[cj];
    const double t = std::clamp(fa / (fa - fb), 0.02, 0.98);
    const Vec3 pa = g.Point(i + (ci & 1), j + ((ci >> 1) & 1), k + ((ci >> 2) & 1));
    const Vec3 pb = g.Point(i + (cj & 1), j + ((cj >> 1) & 1), k + ((cj >> 2) & 1));
    const uint32_t id = static_cast<uint32_t>(mesh.positions.size());
    mesh.positions.push_back(pa + t * (pb - pa));
    edge_vertex.emplace(key, id);
    return id;
  };
  for (int k = 0; k + 1 < g.nz; ++k)
    for (int j = 0; j + 1 < g.ny; ++j)
      for (int i = 0; i + 1 < g.nx; ++i) {
        int cube_mask = 0;
        for (int c = 0; c < 8; ++c) {
          corner_index[c] = g.Index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
          corner_value[c] = val[corner_index[c]];
          if (corner_value[c] < 0.0) cube_mask |= 1 << c;
        }
        if (cube_mask == 0 || cube_mask == 255) continue;
        for (int ti = 0; ti < 6; ++ti) {
          const auto& tet = tt.tets[ti];
          int mask = 0;
          for (int c = 0; c < 4; ++c)
            if ((cube_mask >> tet[c]) & 1) mask |= 1 << c;
          for (const Polygon& poly : tt.cases[ti][mask]) {
            std::array<uint32_t, 4> v;
            for (int e = 0; e < poly.n; ++e)
              v[e] = edge_point(tet[poly.edges[e][0]], tet[poly.edges[e][1]], i, j, k);
            if (poly.n == 3) {
              mesh.triangles.push_back({v[0], v[1], v[2]});
            } else {
              const auto& P = mesh.positions;
              if ((P[v[0]] - P[v[2]]).squaredNorm() <= (P[v[1]] - P[v[3]]).squaredNorm()) {
                mesh.triangles.push_back({v[0], v[1], v[2]});
                mesh.triangles.push_back({v[0], v[2], v[3]});
              } else {
                mesh.triangles.push_back({v[1], v[2], v[3]});
                mesh.triangles.push_back({v[1], v[3], v[0]});
              }
            }
          }
        }
      }
  return mesh;
}

Vec3 FieldGradient(const PosedBody& body, const Vec3& p, double e);

// One damped Newton step of every vertex onto the zero set.
void ProjectOntoSurface(const PosedBody& body, double h, std::vector<Vec3>* positions) {
  const double e = 0.05 * h;
  for (Vec3& p : *positions) {
    const double f = body.Eval(p);
    const Vec3 grad = FieldGradient(body, p, e);
    const double g2 = grad.squaredNorm();
    if (!(g2 > 1e-12)) continue;
    Vec3 step = grad * (f / g2);
    const double len = step.norm();
    if (len > 0.5 * h) step *= 0.5 * h / len;
    p -= step;
  }
}

// Keeps the component with most triangles (the lowest-index one on ties) and
// renumbers vertices in their old order.
void KeepLargestComponent(RawMesh* mesh) {
  const size_t nv = mesh->positions.size();
  std::vector<uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const Triangle& t : mesh->triangles)
    for (int c = 1; c < 3; ++c) {
      const uint32_t a = find(t[0]), b = find(t[c]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  std::vector<size_t> count(nv, 0);
  for (const Triangle& t : mesh->triangles) ++count[find(t[0])];
  const uint32_t best =
      static_cast<uint32_t>(std::max_element(count.begin(), count.end()) - count.begin());
  std::vector<uint32_t> remap(nv, kInvalidIndex);
  std::vector<Vec3> pos;
  for (uint32_t v = 0; v < nv; ++v)
    if (find(v) == best && count[best] > 0) {
      remap[v] = static_cast<uint32_t>(pos.size());
      pos.push_back(mesh->positions[v]);
    }
  std::vector<Triangle> tris;
  for (const Triangle& t : mesh->triangles)
    if (find(t[0]) == best) tris.push_back({remap[t[0]], remap[t[1]], remap[t[2]]});
  mesh->positions = std::move(pos);
  mesh->triangles = std::move(tris);
}

Vec3 FieldGradient(const PosedBody& body, const Vec3& p, double e) {
  Vec3 grad;
  for (int a = 0; a < 3; ++a) {
    Vec3 d = Vec3::Zero();
    d[a] = e;
    grad[a] = (body.Eval(p + d) - body.Eval(p - d)) / (2.0 * e);
  }
  return grad;
}

// Tangential relaxation: each vertex moves half way to the centroid of its
// neighbours within the tangent plane, then back onto the surface. Evens out
// the slivers of marching tetrahedra; connectivity is untouched.
void Relax(const PosedBody& body, double h, const std::vector<Triangle>& tris, int iterations,
           std::vector<Vec3>* positions) {
  const size_t nv = positions->size();
  std::vector<uint32_t> start(nv + 1, 0), adj;
  for (const Triangle& t : tris)
    for (int c = 0; c < 3; ++c) start[t[c] + 1] += 2;
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  adj.resize(start[nv]);
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  for (const Triangle& t : tris)
    for (int c = 0; c < 3; ++c) {
      adj[fill[t[c]]++] = t[(c + 1) % 3];
      adj[fill[t[c]]++] = t[(c + 2) % 3];
    }
  std::vector<Vec3> next(nv);
  for (int it = 0; it < iterations; ++it) {
    const std::vector<Vec3>& P = *positions;
    for (size_t v = 0; v < nv; ++v) {
      if (start[v + 1] == start[v]) {
        next[v] = P[v];
        continue;
      }
      Vec3 c = Vec3::Zero();
      for (uint32_t k = start[v]; k < start[v + 1]; ++k) c += P[adj[k]];
      c /= static_cast<double>(start[v + 1] - start[v]);
      Vec3 d = c - P[v];
      const Vec3 g = FieldGradient(body, P[v], 0.05 * h);
      if (g.squaredNorm() > 1e-12) d -= g * (g.dot(d) / g.squaredNorm());
      next[v] = P[v] + 0.5 * d;
    }
    positions->swap(next);
    ProjectOntoSurface(body, h, positions);
  }
}

RawMesh MakeSurface(const PosedBody& body, double h, const Vec3& offset, bool finish) {
  RawMesh m = Polygonise(body, h, offset);
  if (finish) {
    KeepLargestComponent(&m);
    ProjectOntoSurface(body, h, &m.positions);
    Relax(body, h, m.triangles, 2, &m.positions);
  }
  return m;
}

// ---------------------------------------------------------------- texture

struct Rgb {
  double r, g, b;
};
constexpr Rgb kSkin{0.87, 0.68, 0.55}, kShirt{0.20, 0.45, 0.75}, kTrousers{0.25, 0.25, 0.30},
    kShoes{0.45, 0.22, 0.10};

Rgb Checker(Rgb c, double u, double v) {
  const double cell = 0.05;
  const bool odd = (static_cast<long>(std::floor(u / cell)) + static_cast<long>(std::floor(v / cell))) & 1;
  const double line_u = std::abs(u / 0.10 - std::round(u / 0.10));
  const double line_v = std::abs(v / 0.10 - std::round(v / 0.10));
  double k = odd ? 0.78 : 1.0;
  if (std::min(line_u, line_v) < 0.02) k *= 0.35;
  return {c.r * k, c.g * k, c.b * k};
}

// Tiles: column = axis (x, y, z), row 0 = positive direction, 1 = negative.
// Plane coordinates (pu, pv) of a rest-space point seen from that direction.
Vec2 PlaneCoords(int axis, bool positive, const Vec3& p) {
  switch (axis) {
    case 0: return positive ? Vec2(-p.z(), p.y()) : Vec2(p.z(), p.y());
    case 1: return positive ? Vec2(p.x(), -p.z()) : Vec2(p.x(), p.z());
    default: return positive ? Vec2(p.x(), p.y()) : Vec2(-p.x(), p.y());
  }
}
constexpr double kWinU = 1.4, kWinV = 2.1;
double WindowCentreV(int axis) { return axis == 1 ? 0.0 : 0.85; }

Vec2 TileUv(int axis, bool positive, const Vec3& rest) {
  const Vec2 pc = PlaneCoords(axis, positive, rest);
  const double a = std::clamp(pc.x() / kWinU + 0.5, 0.0, 1.0);
  const double b = std::clamp((pc.y() - WindowCentreV(axis)) / kWinV + 0.5, 0.0, 1.0);
  const int row = positive ? 0 : 1;
  return Vec2((axis + 0.01 + 0.98 * a) / 3.0, ((1 - row) + 0.01 + 0.98 * b) / 2.0);
}

Rgb TexelColour(double u, double v) {
  const int axis = std::min(2, static_cast<int>(u * 3.0));
  const int row = v >= 0.5 ? 0 : 1;
  const double a = (u * 3.0 - axis - 0.01) / 0.98;
  const double b = (v * 2.0 - (1 - row) - 0.01) / 0.98;
  const double pu = (a - 0.5) * kWinU, pv = (b - 0.5) * kWinV + WindowCentreV(axis);
  Rgb c;
  if (axis == 1) {  // top / bottom view: (x, z)
    const double x = std::abs(pu);
    c = (x < 0.12 || x > 0.48) ? kSkin : kShirt;
  } else {
    const double y = pv, x = axis == 2 ? std::abs(pu) : 0.0;
    if (y > 1.47) c = kSkin;
    else if (axis == 2 && x > 0.48 && y > 0.85) c = kSkin;
    else if (y < 0.10) c = kShoes;
    else if (y < 0.92 && x < 0.35) c = kTrousers;
    else c = kShirt;
  }
  return Checker(c, pu, pv);
}

// Material k of n tints the figure's texture with its own hue, so that a
// face drawn with another material's texture shows.
Rgb MaterialTint(Rgb c, int k, int n) {
  if (n <= 1) return c;
  const double hue = 6.0 * k / n;
  auto channel = [&](double offset) {
    const double x = std::fmod(hue + offset, 6.0);
    return std::clamp(std::min(x, 4.0 - x), 0.0, 1.0) * 0.6 + 0.4;
  };
  return {c.r * channel(2.0), c.g * channel(0.0), c.b * channel(4.0)};
}

// Body parts head to feet: the material of a bone is its rank × n / 13.
int FigureMaterialOfBone(FigureBone bone, int n) {
  using FB = FigureBone;
  static constexpr FB kOrder[kFigureBoneCount] = {FB::kHead,      FB::kSpine,     FB::kPelvis,   FB::kUpperArmL,
                                                  FB::kUpperArmR, FB::kForearmL,  FB::kForearmR, FB::kThighL,
                                                  FB::kThighR,    FB::kShinL,     FB::kShinR,    FB::kFootL,
                                                  FB::kFootR};
  const int rank = static_cast<int>(std::find(kOrder, kOrder + kFigureBoneCount, bone) - kOrder);
  return rank * n / kFigureBoneCount;
}

// Several materials: each triangle gets the material of its first corner's
// bone; the frame lists the materials in order of first use (as the OBJ
// reader gives them back).
void AssignFigureMaterials(const std::vector<FigureBone>& vertex_bone, int n, Frame* f) {
  f->materials.clear();
  f->triangle_materials.clear();
  if (n <= 1) return;
  std::vector<uint32_t> slot(n, kInvalidIndex);
  f->triangle_materials.reserve(f->triangles.size());
  for (const Triangle& t : f->triangles) {
    const int k = FigureMaterialOfBone(vertex_bone[t[0]], n);
    if (slot[k] == kInvalidIndex) {
      slot[k] = static_cast<uint32_t>(f->materials.size());
      f->materials.push_back({FigureMaterialName(k), FigureTextureFile(k)});
    }
    f->triangle_materials.push_back(slot[k]);
  }
  f->material_name = f->materials[0].name;
  f->texture_path = f->materials[0].texture_path;
  if (f->materials.size() == 1) f->triangle_materials.clear();
}

Rgb VertexColour(FigureBone bone, const Vec3& rest) {
  using FB = FigureBone;
  const Skeleton& s = RestSkeleton();
  Rgb c;
  switch (bone) {
    case FB::kHead: c = kSkin; break;
    case FB::kForearmL: case FB::kForearmR: {
      const BoneDef& b = s.bones[B(bone)];
      const double t = (rest - b.head).dot(b.tail - b.head) / (b.tail - b.head).squaredNorm();
      c = t > 0.9 ? kSkin : kShirt;
      break;
    }
    case FB::kSpine: case FB::kUpperArmL: case FB::kUpperArmR: c = kShirt; break;
    case FB::kFootL: case FB::kFootR: c = kShoes; break;
    default: c = kTrousers;
  }
  const double cell = 0.05;
  const long parity = static_cast<long>(std::floor(rest.x() / cell)) +
                      static_cast<long>(std::floor(rest.y() / cell)) +
                      static_cast<long>(std::floor(rest.z() / cell));
  const double k = (parity & 1) ? 0.78 : 1.0;
  return {c.r * k, c.g * k, c.b * k};
}

uint8_t ToByte(double x) {
  return static_cast<uint8_t>(std::lround(std::clamp(x, 0.0, 1.0) * 255.0));
}

// Per-corner box-projection UVs from rest-space positions.
void AssignUvs(const std::vector<Vec3>& rest, const std::vector<Triangle>& tris, Frame* frame) {
  std::vector<std::array<uint32_t, 6>> slot(rest.size());
  for (auto& s : slot) s.fill(kInvalidIndex);
  frame->uvs.clear();
  frame->uv_triangles.clear();
  frame->uv_triangles.reserve(tris.size());
  for (const Triangle& t : tris) {
    const Vec3 n = (rest[t[1]] - rest[t[0]]).cross(rest[t[2]] - rest[t[0]]);
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if (std::abs(n[a]) > std::abs(n[axis])) axis = a;
    const bool positive = n[axis] >= 0.0;
    const int tile = axis * 2 + (positive ? 0 : 1);
    Triangle ut;
    for (int c = 0; c < 3; ++c) {
      uint32_t& id = slot[t[c]][tile];
      if (id == kInvalidIndex) {
        id = static_cast<uint32_t>(frame->uvs.size());
        frame->uvs.push_back(TileUv(axis, positive, rest[t[c]]));
      }
      ut[c] = id;
    }
    frame->uv_triangles.push_back(ut);
  }
}

struct Skinning {
  std::vector<std::array<uint8_t, kMaxInfluences>> bone;
  std::vector<std::array<double, kMaxInfluences>> weight;
  std::vector<FigureBone> dominant;
};

bool Adjacent(int a, int b) {
  const auto& bones = RestSkeleton().bones;
  return a == b || B(bones[a].parent) == b || B(bones[b].parent) == a;
}

Skinning ComputeSkinning(const RawMesh& rest, double h) {
  const PosedBody body(RestPose(), h);
  const size_t nv = rest.positions.size();
  std::vector<std::array<double, kFigureBoneCount>> w(nv);
  for (size_t v = 0; v < nv; ++v) {
    const auto d = body.BoneDistances(rest.positions[v]);
    const int best = static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin());
    for (int b = 0; b < kFigureBoneCount; ++b)
      w[v][b] = Adjacent(best, b) ? std::exp(-(d[b] - d[best]) / kSkinFalloff) : 0.0;
  }
  // Smooth over the mesh so that weights are continuous where the nearest
  // bone changes.
  std::vector<std::vector<uint32_t>> nbr(nv);
  for (const Triangle& t : rest.triangles)
    for (int c = 0; c < 3; ++c) {
      nbr[t[c]].push_back(t[(c + 1) % 3]);
      nbr[t[c]].push_back(t[(c + 2) % 3]);
    }
  for (int it = 0; it < 3; ++it) {
    auto next = w;
    for (size_t v = 0; v < nv; ++v) {
      if (nbr[v].empty()) continue;
      for (int b = 0; b < kFigureBoneCount; ++b) {
        double s = 0;
        for (uint32_t n : nbr[v]) s += w[n][b];
        next[v][b] = 0.5 * w[v][b] + 0.5 * s / nbr[v].size();
      }
    }
    w.swap(next);
  }
  Skinning sk;
  sk.bone.resize(nv);
  sk.weight.resize(nv);
  sk.dominant.resize(nv);
  for (size_t v = 0; v < nv; ++v) {
    std::array<int, kFigureBoneCount> order;
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return w[v][a] > w[v][b]; });
    double sum = 0;
    for (int k = 0; k < kMaxInfluences; ++k) sum += w[v][order[k]];
    for (int k = 0; k < kMaxInfluences; ++k) {
      sk.bone[v][k] = static_cast<uint8_t>(order[k]);
      const double x = w[v][order[k]] / sum;
      sk.weight[v][k] = x < 1e-4 ? 0.0 : x;
    }
    double s2 = 0;
    for (double x : sk.weight[v]) s2 += x;
    for (double& x : sk.weight[v]) x /= s2;
    sk.dominant[v] = static_cast<FigureBone>(order[0]);
  }
  return sk;
}

// ---------------------------------------------------------------- pieces

// The figure as a game export (SynthOptions::pieces): the body cut into
// open pieces by bone and by band along the bone, each with its own copies
// of its seam vertices, plus small decorations.
constexpr int kBandsPerBone = 4;  // thirds of the bone, and beyond its tail (hand, toes)

// Body piece key of a triangle: its corners' majority bone x band of its
// rest centroid along that bone.
uint32_t BodyPieceKey(const std::vector<Vec3>& rest, const std::vector<FigureBone>& bone, const Triangle& t) {
  const int b = B(bone[t[1]]) == B(bone[t[2]]) ? B(bone[t[1]]) : B(bone[t[0]]);
  const BoneDef& def = RestSkeleton().bones[b];
  const Vec3 axis = def.tail - def.head;
  const Vec3 centroid = (rest[t[0]] + rest[t[1]] + rest[t[2]]) / 3.0;
  const double along = (centroid - def.head).dot(axis) / axis.squaredNorm();
  const int band = std::clamp(static_cast<int>(std::floor(along * 3.0)), 0, kBandsPerBone - 1);
  return static_cast<uint32_t>(b * kBandsPerBone + band);
}

std::vector<Vec3> AreaNormals(const std::vector<Vec3>& positions, const std::vector<Triangle>& tris) {
  std::vector<Vec3> n(positions.size(), Vec3::Zero());
  for (const Triangle& t : tris) {
    const Vec3 f = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    for (uint32_t v : t) n[v] += f;
  }
  for (Vec3& x : n) {
    const double len = x.norm();
    x = len > 0 ? Vec3(x / len) : Vec3::UnitY();
  }
  return n;
}

// A small piece: a button or an eye (an octahedron floating `gap` off the
// surface) or a feather (a three-triangle fin whose base duplicates a body
// edge exactly: after welding that edge has three faces, non-manifold).
struct Decoration {
  std::vector<Vec3> rest;           // its vertices in the rest pose
  std::vector<Triangle> triangles;  // local indices
  std::vector<uint32_t> duplicates; // per vertex: the body vertex it sits exactly on, or kInvalidIndex
  uint32_t host = 0;                // body vertex whose skin weights it follows (consistent mode)
  FigureBone bone = FigureBone::kPelvis;  // remesh mode: rigid with this bone
};

std::vector<Decoration> MakeDecorations(const RawMesh& rest, const std::vector<FigureBone>& bone,
                                        const SynthOptions& o) {
  std::vector<Decoration> out;
  const std::vector<Vec3> normal = AreaNormals(rest.positions, rest.triangles);
  const size_t T = rest.triangles.size();
  for (int j = 0; j < o.decorations; ++j) {
    // A host triangle inside one bone's part (not across a joint).
    Triangle t = rest.triangles[0];
    for (uint64_t attempt = 0; attempt < 32; ++attempt) {
      const size_t f = std::min(T - 1, static_cast<size_t>(Uniform(o.seed, 11, 64 * j + attempt) * T));
      t = rest.triangles[f];
      if (bone[t[0]] == bone[t[1]] && bone[t[1]] == bone[t[2]]) break;
    }
    Decoration d;
    d.host = t[0];
    d.bone = bone[t[0]];
    const Vec3 p = rest.positions[t[0]], n = normal[t[0]];
    const Vec3 u = (rest.positions[t[1]] - p).normalized(), w = n.cross(u).normalized();
    const bool feather = j % 4 == 0 && !o.remesh;
    if (feather) {
      // Fin along the normal, 3-5 cm, based on the body edge t[0]-t[1].
      const Vec3 a = rest.positions[t[0]], b = rest.positions[t[1]];
      const double length = 0.03 + 0.02 * Uniform(o.seed, 12, j);
      d.rest = {a, b, a + 0.5 * length * n, b + 0.5 * length * n, 0.5 * (a + b) + length * n};
      d.triangles = {{0, 1, 3}, {0, 3, 2}, {2, 3, 4}};
      d.duplicates = {t[0], t[1], kInvalidIndex, kInvalidIndex, kInvalidIndex};
    } else {
      // Octahedron of radius 6-12 mm, 1-4 mm off the surface; every tenth
      // one 2 cm off (beyond the bridge gap: it must follow its host anyway).
      const double r = 0.006 + 0.006 * Uniform(o.seed, 13, j);
      const double gap = j % 10 == 9 ? 0.02 : 0.001 + 0.003 * Uniform(o.seed, 14, j);
      const Vec3 c = p + (r + gap) * n;
      d.rest = {c + r * n, c - r * n, c + r * u, c - r * u, c + r * w, c - r * w};
      d.triangles = {{0, 2, 4}, {0, 4, 3}, {0, 3, 5}, {0, 5, 2}, {1, 4, 2}, {1, 3, 4}, {1, 5, 3}, {1, 2, 5}};
      d.duplicates.assign(6, kInvalidIndex);
    }
    out.push_back(std::move(d));
  }
  return out;
}

// Cuts `frame` into its pieces. `rest` and `bone` per frame vertex;
// `decorations` posed (positions per decoration vertex, in order). Every
// piece gets its own copies of its vertices; the seam copies of two pieces
// in three are pushed 0.8-4 mm along the normal (in or out), so that those
// seams nearly touch instead of welding exactly. Fills truth.vertex_piece
// and extends truth.vertex_bone.
void ExportPieces(const std::vector<Vec3>& rest, const std::vector<Decoration>& decorations,
                  const std::vector<std::vector<Vec3>>& decoration_positions, const SynthOptions& o, Frame* frame,
                  FigureTruth* truth) {
  const std::vector<FigureBone> bone = truth->vertex_bone;
  const size_t nv = frame->positions.size(), nt = frame->triangles.size();
  std::vector<uint32_t> key(nt);
  for (size_t f = 0; f < nt; ++f) key[f] = BodyPieceKey(rest, bone, frame->triangles[f]);
  std::vector<uint32_t> keys(key);
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  std::vector<uint32_t> pieces_of_vertex(nv, 0);  // how many pieces use it
  {
    std::vector<uint32_t> last(nv, kInvalidIndex);
    for (size_t f = 0; f < nt; ++f)
      for (uint32_t v : frame->triangles[f])
        if (last[v] != key[f]) last[v] = key[f], ++pieces_of_vertex[v];
  }
  const std::vector<Vec3> normal = AreaNormals(frame->positions, frame->triangles);

  Frame out;
  out.texture_path = frame->texture_path;
  out.material_name = frame->material_name;
  out.uvs = frame->uvs;
  const bool colors = frame->has_colors(), uvs = frame->has_uvs();
  truth->vertex_bone.clear();
  truth->vertex_piece.clear();
  std::vector<uint32_t> copy(nv, kInvalidIndex);
  for (size_t i = 0; i < keys.size(); ++i) {
    const double push = (i % 3 == 0) ? 0.0 : (i % 2 ? 1.0 : -1.0) * (0.0008 + 0.0032 * Uniform(o.seed, 15, keys[i]));
    std::vector<uint32_t> faces;
    std::vector<uint32_t> verts;
    for (uint32_t f = 0; f < nt; ++f)
      if (key[f] == keys[i]) {
        faces.push_back(f);
        verts.insert(verts.end(), frame->triangles[f].begin(), frame->triangles[f].end());
      }
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
    for (uint32_t v : verts) {
      copy[v] = static_cast<uint32_t>(out.positions.size());
      out.positions.push_back(frame->positions[v] + (pieces_of_vertex[v] > 1 ? push : 0.0) * normal[v]);
      if (colors) out.colors.push_back(frame->colors[v]);
      truth->vertex_bone.push_back(bone[v]);
      truth->vertex_piece.push_back(static_cast<uint32_t>(i));
    }
    for (uint32_t f : faces) {
      const Triangle& t = frame->triangles[f];
      out.triangles.push_back({copy[t[0]], copy[t[1]], copy[t[2]]});
      if (uvs) out.uv_triangles.push_back(frame->uv_triangles[f]);
    }
  }
  // Decorations: one UV and their host's colour each.
  for (size_t j = 0; j < decorations.size(); ++j) {
    const Decoration& d = decorations[j];
    const uint32_t base = static_cast<uint32_t>(out.positions.size());
    const uint32_t host = d.host < nv ? d.host : 0;
    for (size_t k = 0; k < d.rest.size(); ++k) {
      out.positions.push_back(decoration_positions[j][k]);
      if (colors) out.colors.push_back(frame->colors[host]);
      truth->vertex_bone.push_back(d.bone);
      truth->vertex_piece.push_back(static_cast<uint32_t>(keys.size() + j));
    }
    uint32_t uv = 0;
    if (uvs) {
      uv = static_cast<uint32_t>(out.uvs.size());
      out.uvs.push_back(frame->uvs.empty() ? Vec2(0.5, 0.5) : frame->uvs[frame->uv_triangles[0][0]]);
    }
    for (const Triangle& t : d.triangles) {
      out.triangles.push_back({base + t[0], base + t[1], base + t[2]});
      if (uvs) out.uv_triangles.push_back({uv, uv, uv});
    }
  }
  *frame = std::move(out);
}

Status WritePng(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb) {
  AMRG_ASSIGN_OR_RETURN(const std::string png, EncodePng(width, height, rgb));
  return WriteFileAtomic(path, png);
}

// Grid spacing that gives about `target` triangles for this body.
double CalibrateSpacing(const Pose& pose, size_t target, const Vec3& offset_unit) {
  double h = 0.02;
  for (int it = 0; it < 4; ++it) {
    const RawMesh m = MakeSurface(PosedBody(pose, h), h, offset_unit * h, false);
    if (m.triangles.empty()) {
      h *= 0.5;
      continue;
    }
    const double ratio = static_cast<double>(m.triangles.size()) / static_cast<double>(target);
    if (std::abs(ratio - 1.0) < 0.005) break;
    h *= std::sqrt(ratio);
  }
  return h;
}

Vec3 RemeshOffsetUnit(uint64_t seed, int frame) {
  return Vec3(Uniform(seed, 7, 3 * static_cast<uint64_t>(frame)),
              Uniform(seed, 7, 3 * static_cast<uint64_t>(frame) + 1),
              Uniform(seed, 7, 3 * static_cast<uint64_t>(frame) + 2));
}

}  // namespace

// ---------------------------------------------------------------- public API

const char* FigureBoneName(FigureBone bone) {
  static const char* const kNames[kFigureBoneCount] = {
      "pelvis", "spine",   "head",    "upper_arm_l", "forearm_l", "upper_arm_r", "forearm_r",
      "thigh_l", "shin_l", "foot_l", "thigh_r",     "shin_r",    "foot_r"};
  const int i = B(bone);
  return i >= 0 && i < kFigureBoneCount ? kNames[i] : "unknown";
}

FigureBone FigureBoneParent(FigureBone bone) { return RestSkeleton().bones[B(bone)].parent; }

struct FigureGenerator::Impl {
  SynthOptions options;
  Gait gait;
  double h = 0;
  RawMesh rest;           // consistent mode
  Skinning skin;          // consistent mode
  Frame rest_frame;       // rest mesh (+ UVs / colours)
  std::vector<Decoration> decorations;  // pieces mode
};

FigureGenerator::FigureGenerator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FigureGenerator::~FigureGenerator() = default;
FigureGenerator::FigureGenerator(FigureGenerator&&) noexcept = default;
FigureGenerator& FigureGenerator::operator=(FigureGenerator&&) noexcept = default;

const SynthOptions& FigureGenerator::options() const { return impl_->options; }
double FigureGenerator::grid_spacing() const { return impl_->h; }
const Frame& FigureGenerator::rest_mesh() const { return impl_->rest_frame; }

StatusOr<FigureGenerator> FigureGenerator::Create(const SynthOptions& options) {
  if (options.frames < 1 || options.frames > 1000000)
    return InvalidArgument("synth: --frames must be in [1, 1000000], got " +
                           std::to_string(options.frames));
  if (options.triangles < 2000 || options.triangles > 20000000)
    return InvalidArgument("synth: --triangles must be in [2000, 20000000], got " +
                           std::to_string(options.triangles));
  if (!(options.fps > 0.0) || !std::isfinite(options.fps))
    return InvalidArgument("synth: --fps must be positive");
  if (options.texture && (options.texture_size < 16 || options.texture_size > 16384))
    return InvalidArgument("synth: texture size must be in [16, 16384]");
  if (options.pieces && (options.decorations < 0 || options.decorations > 1000))
    return InvalidArgument("synth: --decorations must be in [0, 1000], got " + std::to_string(options.decorations));
  if (options.materials < 1 || options.materials > kFigureBoneCount)
    return InvalidArgument("synth: --materials must be in [1, 13], got " + std::to_string(options.materials));
  if (options.materials > 1 && !options.texture)
    return InvalidArgument("synth: --materials needs --texture (each material is its own texture)");
  if (options.pieces && options.materials > 1)
    return InvalidArgument("synth: --pieces with --materials is not supported (the pieces do not carry per-face materials)");
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->gait = MakeGait(options.seed);
  if (options.remesh) {
    const PoseResult p0 = ComputePose(options, impl->gait, 0);
    impl->h = CalibrateSpacing(p0.pose, options.triangles, RemeshOffsetUnit(options.seed, 0));
  } else {
    impl->h = CalibrateSpacing(RestPose(), options.triangles, Vec3::Zero());
    const PosedBody rest(RestPose(), impl->h);
    impl->rest = MakeSurface(rest, impl->h, Vec3::Zero(), true);
    if (impl->rest.triangles.empty()) return Internal("synth: empty rest surface");
    impl->skin = ComputeSkinning(impl->rest, impl->h);
    Frame& f = impl->rest_frame;
    f.positions = impl->rest.positions;
    f.triangles = impl->rest.triangles;
    if (options.texture) {
      AssignUvs(impl->rest.positions, impl->rest.triangles, &f);
    }
    if (options.vertex_colors) {
      f.colors.resize(f.positions.size());
      for (size_t v = 0; v < f.positions.size(); ++v) {
        const Rgb c = VertexColour(impl->skin.dominant[v], f.positions[v]);
        f.colors[v] = Rgb8{ToByte(c.r), ToByte(c.g), ToByte(c.b)};
      }
    }
    if (options.texture) {
      f.texture_path = kFigureTextureFile;
      f.material_name = kFigureMaterial;
      AssignFigureMaterials(impl->skin.dominant, options.materials, &f);
    }
  }
  if (options.pieces) {
    if (options.remesh) {  // decorations are placed on the rest pose, whatever the mode
      const RawMesh rest = MakeSurface(PosedBody(RestPose(), impl->h), impl->h, Vec3::Zero(), true);
      if (rest.triangles.empty()) return Internal("synth: empty rest surface");
      impl->decorations = MakeDecorations(rest, ComputeSkinning(rest, impl->h).dominant, options);
    } else {
      impl->decorations = MakeDecorations(impl->rest, impl->skin.dominant, options);
    }
  }
  return FigureGenerator(std::move(impl));
}

StatusOr<FigureFrame> FigureGenerator::MakeFrame(int t) const {
  const Impl& m = *impl_;
  if (t < 0 || t >= m.options.frames)
    return InvalidArgument("synth: frame " + std::to_string(t) + " out of range [0, " +
                           std::to_string(m.options.frames) + ")");
  const PoseResult pr = ComputePose(m.options, m.gait, t);
  const Skeleton& skel = RestSkeleton();
  FigureFrame out;
  FigureTruth& truth = out.truth;
  for (int b = 0; b < kFigureBoneCount; ++b) {
    truth.bone_head[b] = pr.pose[b].Apply(skel.bones[b].head);
    truth.bone_tail[b] = pr.pose[b].Apply(skel.bones[b].tail);
  }
  truth.hand_left = pr.pose[B(FigureBone::kForearmL)].Apply(skel.hand_centre_l);
  truth.hand_right = pr.pose[B(FigureBone::kForearmR)].Apply(skel.hand_centre_r);
  truth.hip_left = pr.hip_target;
  truth.contact = pr.contact;

  Frame& f = out.frame;
  const bool tex = m.options.texture;
  if (!m.options.remesh) {
    f = m.rest_frame;
    const size_t nv = m.rest.positions.size();
    for (size_t v = 0; v < nv; ++v) {
      const Vec3& p = m.rest.positions[v];
      Vec3 q = Vec3::Zero();
      for (int k = 0; k < kMaxInfluences; ++k) {
        const double w = m.skin.weight[v][k];
        if (w != 0.0) q += w * pr.pose[m.skin.bone[v][k]].Apply(p);
      }
      f.positions[v] = q;
    }
    truth.vertex_bone = m.skin.dominant;
    if (m.options.pieces) {
      // Decorations move with their host vertex's skin weights (a
      // duplicated base vertex: exactly as the body vertex it sits on).
      std::vector<std::vector<Vec3>> placed(m.decorations.size());
      for (size_t j = 0; j < m.decorations.size(); ++j) {
        const Decoration& d = m.decorations[j];
        for (size_t k = 0; k < d.rest.size(); ++k) {
          if (d.duplicates[k] != kInvalidIndex) {
            placed[j].push_back(f.positions[d.duplicates[k]]);
            continue;
          }
          Vec3 q = Vec3::Zero();
          for (int i = 0; i < kMaxInfluences; ++i) {
            const double w = m.skin.weight[d.host][i];
            if (w != 0.0) q += w * pr.pose[m.skin.bone[d.host][i]].Apply(d.rest[k]);
          }
          placed[j].push_back(q);
        }
      }
      ExportPieces(m.rest.positions, m.decorations, placed, m.options, &f, &truth);
    }
    return out;
  }

  const PosedBody body(pr.pose, m.h);
  RawMesh mesh = MakeSurface(body, m.h, RemeshOffsetUnit(m.options.seed, t) * m.h, true);
  if (mesh.triangles.empty())
    return Internal("synth: frame " + std::to_string(t) + " produced an empty surface");
  const size_t nv = mesh.positions.size();
  truth.vertex_bone.resize(nv);
  std::vector<Vec3> rest(nv);
  for (size_t v = 0; v < nv; ++v) {
    const auto d = body.BoneDistances(mesh.positions[v]);
    const int best = static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin());
    truth.vertex_bone[v] = static_cast<FigureBone>(best);
    rest[v] = pr.pose[best].ApplyInverse(mesh.positions[v]);
  }
  f.positions = std::move(mesh.positions);
  f.triangles = std::move(mesh.triangles);
  if (tex) {
    AssignUvs(rest, f.triangles, &f);
    f.texture_path = kFigureTextureFile;
    f.material_name = kFigureMaterial;
    AssignFigureMaterials(truth.vertex_bone, m.options.materials, &f);
  }
  if (m.options.vertex_colors) {
    f.colors.resize(nv);
    for (size_t v = 0; v < nv; ++v) {
      const Rgb c = VertexColour(truth.vertex_bone[v], rest[v]);
      f.colors[v] = Rgb8{ToByte(c.r), ToByte(c.g), ToByte(c.b)};
    }
  }
  if (m.options.pieces) {
    std::vector<std::vector<Vec3>> placed(m.decorations.size());
    for (size_t j = 0; j < m.decorations.size(); ++j)
      for (const Vec3& p : m.decorations[j].rest) placed[j].push_back(pr.pose[B(m.decorations[j].bone)].Apply(p));
    ExportPieces(rest, m.decorations, placed, m.options, &f, &truth);
  }
  return out;
}

Status FigureGenerator::WriteTexture(const std::string& path, int material) const {
  const int n = impl_->options.texture_size;
  std::vector<uint8_t> rgb(static_cast<size_t>(n) * n * 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const double u = (x + 0.5) / n, v = 1.0 - (y + 0.5) / n;
      const Rgb c = MaterialTint(TexelColour(u, v), material, impl_->options.materials);
      uint8_t* px = &rgb[(static_cast<size_t>(y) * n + x) * 3];
      px[0] = ToByte(c.r);
      px[1] = ToByte(c.g);
      px[2] = ToByte(c.b);
    }
  return WritePng(path, n, n, rgb);
}

StatusOr<FigureFrame> MakeFigureFrame(const SynthOptions& options, int t) {
  AMRG_ASSIGN_OR_RETURN(FigureGenerator gen, FigureGenerator::Create(options));
  return gen.MakeFrame(t);
}

StatusOr<std::vector<Frame>> MakeFigureSequence(const SynthOptions& options) {
  AMRG_ASSIGN_OR_RETURN(FigureGenerator gen, FigureGenerator::Create(options));
  std::vector<Frame> frames;
  frames.reserve(options.frames);
  for (int t = 0; t < options.frames; ++t) {
    AMRG_ASSIGN_OR_RETURN(FigureFrame f, gen.MakeFrame(t));
    frames.push_back(std::move(f.frame));
  }
  return frames;
}

Status WriteFigureMaterials(const FigureGenerator& generator, const std::string& dir, WriteOptions* writer) {
  const SynthOptions& o = generator.options();
  if (!o.texture) return Status::Ok();
  const bool obj = writer->format == MeshFormat::kObj;
  const std::string mtl = dir + "/" + kFigureMtlFile;
  if (o.materials <= 1) {
    AMRG_RETURN_IF_ERROR(generator.WriteTexture(dir + "/" + kFigureTextureFile));
    if (obj) AMRG_RETURN_IF_ERROR(WriteMtl(mtl, kFigureMaterial, kFigureTextureFile));
  } else {
    std::vector<Material> materials;
    for (int k = 0; k < o.materials; ++k) {
      materials.push_back({FigureMaterialName(k), FigureTextureFile(k)});
      AMRG_RETURN_IF_ERROR(generator.WriteTexture(dir + "/" + FigureTextureFile(k), k));
    }
    if (obj) AMRG_RETURN_IF_ERROR(WriteMtl(mtl, materials));
  }
  if (obj) {
    writer->mtl_file_name = kFigureMtlFile;
    writer->material_name = kFigureMaterial;
  }
  return Status::Ok();
}

std::string FigureMaterialName(int material) { return "figure_" + std::to_string(material); }
std::string FigureTextureFile(int material) { return "figure_texture_" + std::to_string(material) + ".png"; }

}  // namespace amrg

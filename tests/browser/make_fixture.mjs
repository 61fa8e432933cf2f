#!/usr/bin/env node
// Writes a small skinned, animated .glb in the layout amrg-decode --gltf uses,
// and the OBJ frames it must reproduce, to test the harness itself without the
// C++ exporter:
//
//   node tests/browser/make_fixture.mjs OUT_DIR [--frames 12] [--fps 25] [--perturb]
//
// OUT_DIR/fixture.glb and OUT_DIR/frames/frame_0000.obj, ... Two segments
// (amrg_segment_0: frames [0, F/2), amrg_segment_1: the rest), each a bent
// tube with its own two-joint skeleton; the segment not playing is collapsed
// by a STEP scale of 0 on its root joint (keys at half frames). glTF vertices past the OBJ's vertex
// count are seam copies (as in the exporter). The OBJ positions are the
// glTF 2.0 skinning formula evaluated here in node (sum_j w_j * world(joint_j)
// * inverseBind_j * p), independent of GLTFLoader / AnimationMixer.
// A 64 x 64 PNG texture (red at the top, blue at the bottom, checkered) is
// embedded in the .glb and referenced by the OBJ frames' fixture.mtl.
// --perturb moves one vertex of each OBJ frame by 1% of the diagonal, --flip-v
// writes the glTF UVs without flipping v (glTF's origin is the top left, OBJ's
// the bottom left): the harness must fail on either.
import fs from 'node:fs';
import path from 'node:path';
import zlib from 'node:zlib';
import * as THREE from 'three';

// ---- a small RGB PNG (node's zlib; CRC-32 computed here) ----
const CRC = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; ++k) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(buf) {
  let c = 0xffffffff;
  for (const b of buf) c = CRC[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}
function png(width, height, pixel) {
  const raw = Buffer.alloc((3 * width + 1) * height);
  for (let y = 0; y < height; ++y) {
    for (let x = 0; x < width; ++x) raw.set(pixel(x, y), y * (3 * width + 1) + 1 + 3 * x);
  }
  const chunk = (type, data) => {
    const len = Buffer.alloc(4); len.writeUInt32BE(data.length);
    const body = Buffer.concat([Buffer.from(type, 'ascii'), data]);
    const crc = Buffer.alloc(4); crc.writeUInt32BE(crc32(body));
    return Buffer.concat([len, body, crc]);
  };
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(width, 0); ihdr.writeUInt32BE(height, 4); ihdr[8] = 8; ihdr[9] = 2; // 8-bit RGB
  return Buffer.concat([Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]),
    chunk('IHDR', ihdr), chunk('IDAT', zlib.deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]);
}
// Image row 0 is the top: red there, blue at the bottom, a checker in u.
const TEXTURE = png(64, 64, (x, y) => {
  const t = y / 63, dark = ((x >> 3) + (y >> 3)) & 1 ? 0.6 : 1;
  return [Math.round(230 * (1 - t) * dark + 20), Math.round(60 * dark + 20), Math.round(230 * t * dark + 20)];
});

const argv = process.argv.slice(2);
let outDir = null, frames = 12, fps = 25, perturb = false, flipV = false;
for (let i = 0; i < argv.length; ++i) {
  if (argv[i] === '--frames') frames = Number(argv[++i]);
  else if (argv[i] === '--fps') fps = Number(argv[++i]);
  else if (argv[i] === '--perturb') perturb = true;
  else if (argv[i] === '--flip-v') flipV = true;
  else if (!outDir) outDir = argv[i];
  else { console.error(`error: unexpected ${argv[i]}`); process.exit(2); }
}
if (!outDir || !(frames >= 2) || !(fps > 0)) {
  console.error('usage: node make_fixture.mjs OUT_DIR [--frames 12] [--fps 25] [--perturb] [--flip-v]');
  process.exit(2);
}

// ---- geometry: a tube along Y (height 1.6, radius 0.12), rings x sides ----
const RINGS = 25, SIDES = 16, H = 1.6, R = 0.12;
const base = [], uv = [], weights = [];
for (let r = 0; r < RINGS; ++r) {
  const y = (H * r) / (RINGS - 1);
  // Weight of joint 1 (the elbow at y = H/2): smoothstep over the middle fifth.
  const s = Math.min(1, Math.max(0, (y - 0.4 * H) / (0.2 * H)));
  const w1 = s * s * (3 - 2 * s);
  for (let k = 0; k < SIDES; ++k) {
    const a = (2 * Math.PI * k) / SIDES;
    base.push([R * Math.cos(a), y, R * Math.sin(a)]);
    uv.push([k / SIDES, r / (RINGS - 1)]);
    weights.push([1 - w1, w1]);
  }
}
const V = base.length;
const tris = [];
for (let r = 0; r + 1 < RINGS; ++r) {
  for (let k = 0; k < SIDES; ++k) {
    const a = r * SIDES + k, b = r * SIDES + ((k + 1) % SIDES), c = a + SIDES, d = b + SIDES;
    tris.push([a, c, b], [b, c, d]);
  }
}
// Seam copies: the k = 0 column again (u = 1), appended after V; the last
// column of quads uses them, as an exporter splitting a UV seam would.
const seam = [];
for (let r = 0; r < RINGS; ++r) seam.push(r * SIDES);
const gPos = base.concat(seam.map((i) => base[i]));
const gUv = uv.concat(seam.map((_, r) => [1, r / (RINGS - 1)])); // OBJ convention (origin bottom left)
const gW = weights.concat(seam.map((i) => weights[i]));
const seamOf = (i) => (i % SIDES === 0 ? V + i / SIDES : i);
for (const t of tris) {
  // quads between column SIDES-1 and column 0 use the seam copies for column 0
  const cols = t.map((i) => i % SIDES);
  if (cols.includes(SIDES - 1) && cols.includes(0)) for (let j = 0; j < 3; ++j) if (cols[j] === 0) t[j] = seamOf(t[j]);
}

// ---- animation: per segment, joint0 translates in x, joint1 bends about Z ----
const half = Math.floor(frames / 2);
const segments = [
  { first: 0, count: half, offset: 0 },
  { first: half, count: frames - half, offset: 0.3 },
];
function pose(seg, k) {
  const u = k / (frames - 1);
  return {
    t0: [seg.offset + 0.4 * u, 0, 0],
    q1: new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), 1.1 * Math.sin(Math.PI * u)),
    q0: new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), 0.6 * u),
  };
}
const J1_LOCAL = [0, H / 2, 0];

// ---- buffers ----
const chunks = [];
let binLength = 0;
const bufferViews = [], accessors = [];
function addView(typed, target) {
  const pad = (4 - (binLength % 4)) % 4;
  if (pad) { chunks.push(new Uint8Array(pad)); binLength += pad; }
  const bytes = new Uint8Array(typed.buffer, typed.byteOffset, typed.byteLength);
  const view = { buffer: 0, byteOffset: binLength, byteLength: bytes.byteLength };
  if (target) view.target = target;
  chunks.push(bytes); binLength += bytes.byteLength;
  bufferViews.push(view);
  return bufferViews.length - 1;
}
function addAccessor(typed, type, componentType, count, extra = {}, target) {
  accessors.push({ bufferView: addView(typed, target), componentType, count, type, ...extra });
  return accessors.length - 1;
}
function minMax(rows) {
  const n = rows[0].length, min = Array(n).fill(Infinity), max = Array(n).fill(-Infinity);
  for (const r of rows) for (let k = 0; k < n; ++k) { min[k] = Math.min(min[k], Math.fround(r[k])); max[k] = Math.max(max[k], Math.fround(r[k])); }
  return { min, max };
}
const FLOAT = 5126, USHORT = 5123, UINT = 5125, ARRAY = 34962, ELEMENTS = 34963;

const posAcc = addAccessor(Float32Array.from(gPos.flat()), 'VEC3', FLOAT, gPos.length, minMax(gPos), ARRAY);
const uvAcc = addAccessor(Float32Array.from(gUv.flatMap(([u, v]) => [u, flipV ? v : 1 - v])), 'VEC2', FLOAT, gUv.length, {}, ARRAY);
// Only joints with a non-zero weight are listed (unused slots: joint 0, weight 0).
const influences = gW.map((w) => [[0, w[0]], [1, w[1]]].filter(([, x]) => x > 0));
const pad4 = (a) => a.concat(Array(4 - a.length).fill(0));
const jointsAcc = addAccessor(Uint16Array.from(influences.flatMap((l) => pad4(l.map(([j]) => j)))), 'VEC4', USHORT, gW.length, {}, ARRAY);
const wAcc = addAccessor(Float32Array.from(influences.flatMap((l) => pad4(l.map(([, x]) => x)))), 'VEC4', FLOAT, gW.length, {}, ARRAY);
const idxAcc = addAccessor(Uint32Array.from(tris.flat()), 'SCALAR', UINT, tris.length * 3, {}, ELEMENTS);
// Inverse bind matrices: joint0 at the origin, joint1 at J1_LOCAL (rest pose).
const ibm = [new THREE.Matrix4(), new THREE.Matrix4().makeTranslation(...J1_LOCAL).invert()];
const ibmAcc = addAccessor(Float32Array.from(ibm.flatMap((m) => m.elements)), 'MAT4', FLOAT, 2);

const nodes = [], skins = [], samplers = [], channels = [];
const times = Array.from({ length: frames }, (_, k) => k / fps);
const timeAcc = addAccessor(Float32Array.from(times), 'SCALAR', FLOAT, frames, { min: [times[0]], max: [times[frames - 1]] });
const sceneNodes = [];
segments.forEach((seg, s) => {
  const j0 = nodes.length, j1 = j0 + 1, meshNode = j0 + 2;
  nodes.push({ name: `amrg_segment_${s}_joint_0`, children: [j1] });
  nodes.push({ name: `amrg_segment_${s}_joint_1`, translation: J1_LOCAL });
  nodes.push({ name: `amrg_segment_${s}`, mesh: 0, skin: s, extras: { amrg: { first_frame: seg.first, frame_count: seg.count } } });
  sceneNodes.push(j0, meshNode);
  skins.push({ joints: [j0, j1], inverseBindMatrices: ibmAcc, skeleton: j0 });
  const P = times.map((_, k) => pose(seg, k));
  const add = (node, pathName, data, type, interpolation = 'LINEAR') => {
    samplers.push({ input: timeAcc, output: addAccessor(Float32Array.from(data), type, FLOAT, frames), interpolation });
    channels.push({ sampler: samplers.length - 1, target: { node, path: pathName } });
  };
  add(j0, 'translation', P.flatMap((p) => p.t0), 'VEC3');
  add(j0, 'rotation', P.flatMap((p) => p.q0.toArray()), 'VEC4');
  add(j1, 'rotation', P.flatMap((p) => p.q1.toArray()), 'VEC4');
  // Visibility: STEP keys half a frame before the segment's first frame and
  // half a frame before the next segment's, never at a frame's own time: at
  // t = K / fps exactly a float32 key time may round above t and a STEP key
  // there would not have been reached yet.
  const sTimes = [0], sOn = [seg.first === 0 ? 1 : 0];
  if (seg.first > 0) { sTimes.push((seg.first - 0.5) / fps); sOn.push(1); }
  if (seg.first + seg.count < frames) { sTimes.push((seg.first + seg.count - 0.5) / fps); sOn.push(0); }
  const sAcc = addAccessor(Float32Array.from(sTimes), 'SCALAR', FLOAT, sTimes.length, { min: [sTimes[0]], max: [sTimes[sTimes.length - 1]] });
  samplers.push({ input: sAcc, output: addAccessor(Float32Array.from(sOn.flatMap((x) => [x, x, x])), 'VEC3', FLOAT, sTimes.length), interpolation: 'STEP' });
  channels.push({ sampler: samplers.length - 1, target: { node: j0, path: 'scale' } });
});

const json = {
  asset: { version: '2.0', generator: 'amrg tests/browser/make_fixture.mjs' },
  scene: 0,
  scenes: [{ name: 'amrg', nodes: sceneNodes, extras: { amrg: { fps, frame_count: frames } } }],
  nodes,
  meshes: [{ name: 'tube', primitives: [{ attributes: { POSITION: posAcc, TEXCOORD_0: uvAcc, JOINTS_0: jointsAcc, WEIGHTS_0: wAcc }, indices: idxAcc, material: 0 }] }],
  materials: [{ name: 'tube', pbrMetallicRoughness: { baseColorTexture: { index: 0 }, metallicFactor: 0, roughnessFactor: 0.8 }, doubleSided: true }],
  textures: [{ source: 0, sampler: 0 }],
  samplers: [{ magFilter: 9729, minFilter: 9987, wrapS: 10497, wrapT: 10497 }],
  images: [{ bufferView: addView(new Uint8Array(TEXTURE)), mimeType: 'image/png' }],
  skins,
  animations: [{ name: 'amrg', samplers, channels }],
  accessors,
  bufferViews,
  buffers: [{ byteLength: 0 }],
};
const padBin = (4 - (binLength % 4)) % 4;
if (padBin) { chunks.push(new Uint8Array(padBin)); binLength += padBin; }
json.buffers[0].byteLength = binLength;
let jsonBytes = Buffer.from(JSON.stringify(json), 'utf8');
jsonBytes = Buffer.concat([jsonBytes, Buffer.alloc((4 - (jsonBytes.length % 4)) % 4, 0x20)]);
const header = Buffer.alloc(12), jh = Buffer.alloc(8), bh = Buffer.alloc(8);
const total = 12 + 8 + jsonBytes.length + 8 + binLength;
header.writeUInt32LE(0x46546c67, 0); header.writeUInt32LE(2, 4); header.writeUInt32LE(total, 8);
jh.writeUInt32LE(jsonBytes.length, 0); jh.writeUInt32LE(0x4e4f534a, 4);
bh.writeUInt32LE(binLength, 0); bh.writeUInt32LE(0x004e4942, 4);
fs.mkdirSync(path.join(outDir, 'frames'), { recursive: true });
fs.writeFileSync(path.join(outDir, 'fixture.glb'), Buffer.concat([header, jh, jsonBytes, bh, ...chunks.map((c) => Buffer.from(c.buffer, c.byteOffset, c.byteLength))]));

// ---- the OBJ frames: glTF skinning evaluated here ----
const f32 = (x) => Math.fround(x);
for (let k = 0; k < frames; ++k) {
  const seg = segments.find((s) => k >= s.first && k < s.first + s.count);
  const p = pose(seg, k);
  // Quantise the pose as the .glb stores it (float32).
  const q0 = new THREE.Quaternion(...p.q0.toArray().map(f32)), q1 = new THREE.Quaternion(...p.q1.toArray().map(f32));
  const w0 = new THREE.Matrix4().compose(new THREE.Vector3(...p.t0.map(f32)), q0, new THREE.Vector3(1, 1, 1));
  const w1 = w0.clone().multiply(new THREE.Matrix4().compose(new THREE.Vector3(...J1_LOCAL.map(f32)), q1, new THREE.Vector3(1, 1, 1)));
  const M = [w0.clone().multiply(ibm[0]), w1.clone().multiply(ibm[1])];
  const lines = [`# make_fixture frame ${k} (segment ${segments.indexOf(seg)})`, 'mtllib fixture.mtl', 'usemtl tube'];
  let diag = 0;
  const out = base.map((b, i) => {
    const v = new THREE.Vector3(), q = new THREE.Vector3();
    for (let j = 0; j < 2; ++j) v.addScaledVector(q.set(...b.map(f32)).applyMatrix4(M[j]), f32(weights[i][j]));
    return v;
  });
  if (perturb) {
    const box = new THREE.Box3().setFromPoints(out);
    diag = box.getSize(new THREE.Vector3()).length();
    out[Math.floor(V / 3)].x += 0.01 * diag;
  }
  for (const v of out) lines.push(`v ${v.x.toFixed(7)} ${v.y.toFixed(7)} ${v.z.toFixed(7)}`);
  for (const [u, v] of gUv) lines.push(`vt ${u.toFixed(7)} ${v.toFixed(7)}`);
  for (const t of tris) lines.push(`f ${t.map((i) => `${(i >= V ? seam[i - V] : i) + 1}/${i + 1}`).join(' ')}`);
  fs.writeFileSync(path.join(outDir, 'frames', `frame_${String(k).padStart(4, '0')}.obj`), lines.join('\n') + '\n');
}
fs.writeFileSync(path.join(outDir, 'frames', 'fixture_texture.png'), TEXTURE);
fs.writeFileSync(path.join(outDir, 'frames', 'fixture.mtl'), 'newmtl tube\nKd 1 1 1\nmap_Kd fixture_texture.png\n');
console.log(`${path.join(outDir, 'fixture.glb')}: ${frames} frames at ${fps} fps, 2 segments, ${V} OBJ vertices + ${seam.length} seam copies`);

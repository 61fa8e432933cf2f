#!/usr/bin/env node
// Prints the first frame of each amrg_segment_<s> node of a .glb after the
// first segment (one per line; --all: of every segment), read from the GLB's
// JSON chunk (nodes[i].extras.amrg.first_frame).
import fs from 'node:fs';

const args = process.argv.slice(2);
const all = args[0] === '--all';
const file = all ? args[1] : args[0];
if (!file) { console.error('usage: node segments.mjs [--all] FILE.glb'); process.exit(2); }
const b = fs.readFileSync(file);
if (b.length < 20 || b.readUInt32LE(0) !== 0x46546c67 || b.readUInt32LE(16) !== 0x4e4f534a) {
  console.error(`error: ${file} is not a GLB with a JSON chunk`); process.exit(1);
}
const json = JSON.parse(b.subarray(20, 20 + b.readUInt32LE(12)).toString('utf8'));
const firsts = (json.nodes || [])
  .filter((n) => /^amrg_segment_\d+$/.test(n.name || '') && Number.isInteger(n.extras?.amrg?.first_frame))
  .map((n) => n.extras.amrg.first_frame)
  .sort((x, y) => x - y);
for (const f of all ? firsts : firsts.filter((f) => f > 0)) console.log(f);

// Decoded-frame helpers: natural sort of a frames directory and the `v x y z`
// lines of an OBJ file.
import fs from 'node:fs';
import path from 'node:path';

/** Natural order: digit runs compare as numbers ("f2" < "f10"). */
export function naturalCompare(a, b) {
  const ra = a.match(/\d+|\D+/g) || [];
  const rb = b.match(/\d+|\D+/g) || [];
  for (let i = 0; i < Math.min(ra.length, rb.length); ++i) {
    const x = ra[i], y = rb[i];
    if (x === y) continue;
    const dx = /^\d/.test(x), dy = /^\d/.test(y);
    if (dx && dy) {
      const nx = BigInt(x), ny = BigInt(y);
      if (nx !== ny) return nx < ny ? -1 : 1;
      if (x.length !== y.length) return x.length - y.length;
    }
    return x < y ? -1 : 1;
  }
  return ra.length - rb.length;
}

/** The .obj files of dir, in natural order. */
export function listObjFrames(dir) {
  return fs.readdirSync(dir)
    .filter((f) => f.toLowerCase().endsWith('.obj') && fs.statSync(path.join(dir, f)).isFile())
    .sort(naturalCompare);
}

/** The vertex positions of an OBJ file as a Float64Array (x, y, z, ...). */
export function readObjVertices(file) {
  const text = fs.readFileSync(file, 'utf8');
  const out = [];
  let lineNo = 0;
  for (const line of text.split('\n')) {
    ++lineNo;
    if (line.length < 2 || line[0] !== 'v' || (line[1] !== ' ' && line[1] !== '\t')) continue;
    const t = line.trim().split(/\s+/);
    if (t.length < 4) throw new Error(`${file}:${lineNo}: vertex line with fewer than 3 coordinates`);
    for (let k = 1; k <= 3; ++k) {
      const x = Number(t[k]);
      if (!Number.isFinite(x)) throw new Error(`${file}:${lineNo}: bad coordinate "${t[k]}"`);
      out.push(x);
    }
  }
  return Float64Array.from(out);
}

/** Axis-aligned bounding box {min:[3], max:[3], diagonal}. */
export function boundingBox(xyz) {
  const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < xyz.length; i += 3) {
    for (let k = 0; k < 3; ++k) {
      if (xyz[i + k] < min[k]) min[k] = xyz[i + k];
      if (xyz[i + k] > max[k]) max[k] = xyz[i + k];
    }
  }
  const diagonal = Math.hypot(max[0] - min[0], max[1] - min[1], max[2] - min[2]);
  return { min, max, diagonal };
}

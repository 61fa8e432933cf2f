#!/usr/bin/env node
// Compares what three.js draws from an amrg .glb with the decoded OBJ frame.
//
//   node tests/browser/skinned_positions.mjs --glb OUT.glb --frames DECODED_DIR
//        --frame K --png OUT.png [--samples 64] [--tolerance 1e-3]
//        [--isolate-segment] [--chromium /usr/bin/chromium] [--timeout-ms 60000]
//
// In headless Chromium (page.html / page.js, served by lib/server.mjs) the
// .glb is loaded with GLTFLoader, its single animation played with an
// AnimationMixer at t = K / fps (fps from scenes[0].extras.amrg.fps), and the
// skinned world positions of `samples` vertex indices spread evenly over
// 0..V-1 read back (SkinnedMesh.getVertexPosition: morph targets, then bones; then matrixWorld), V being
// the vertex count of DECODED_DIR's K-th .obj in natural order. Vertex i < V
// of the covering segment (node amrg_segment_<s>, extras.amrg.first_frame /
// frame_count) must be vertex i of that OBJ: the largest distance divided by
// the OBJ's bounding-box diagonal must be <= tolerance. The page also renders
// the frame unlit twice with one camera, the glTF and the OBJ (OBJLoader +
// MTLLoader), and the two must agree on all but --image-tolerance of the
// pixels (silhouette, and colour: texture through the UVs, vertex colours);
// --reference-png keeps the OBJ's rendering. Then it renders the glTF frame
// lit, as a viewer would, and that screenshot is written to OUT.png.
//
// Prints one JSON line; exit 0 when within tolerance, 1 with `error: ...`
// otherwise (2 on bad usage). Server and browser are always closed.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';
import { startServer } from './lib/server.mjs';
import { listObjFrames, readObjVertices, boundingBox } from './lib/obj.mjs';

function usage(msg) {
  if (msg) console.error(`error: ${msg}`);
  console.error('usage: node skinned_positions.mjs --glb OUT.glb --frames DECODED_DIR --frame K --png OUT.png ' +
                '[--samples 64] [--tolerance 1e-3] [--image-tolerance 0.01] [--reference-png REF.png] [--no-image-compare] ' +
                '[--isolate-segment] [--chromium PATH] [--timeout-ms 60000]');
  process.exit(2);
}

const opt = { samples: 64, tolerance: 1e-3, chromium: '/usr/bin/chromium', timeoutMs: 60000, isolate: false,
              imageTolerance: 0.01, compare: true, referencePng: null };
{
  const argv = process.argv.slice(2);
  const need = (i) => { if (i + 1 >= argv.length) usage(`${argv[i]} needs a value`); return argv[i + 1]; };
  for (let i = 0; i < argv.length; ++i) {
    const a = argv[i];
    switch (a) {
      case '--glb': opt.glb = need(i); ++i; break;
      case '--frames': opt.frames = need(i); ++i; break;
      case '--frame': opt.frame = Number(need(i)); ++i; break;
      case '--png': opt.png = need(i); ++i; break;
      case '--samples': opt.samples = Number(need(i)); ++i; break;
      case '--tolerance': opt.tolerance = Number(need(i)); ++i; break;
      case '--chromium': opt.chromium = need(i); ++i; break;
      case '--timeout-ms': opt.timeoutMs = Number(need(i)); ++i; break;
      case '--isolate-segment': opt.isolate = true; break;
      case '--reference-png': opt.referencePng = need(i); ++i; break;
      case '--image-tolerance': opt.imageTolerance = Number(need(i)); ++i; break;
      case '--no-image-compare': opt.compare = false; break;
      case '-h': case '--help': usage(); break;
      default: usage(`unknown argument ${a}`);
    }
  }
  if (!opt.glb || !opt.frames || opt.frame === undefined || !opt.png) usage('--glb, --frames, --frame and --png are required');
  if (!Number.isInteger(opt.frame) || opt.frame < 0) usage('--frame must be an integer >= 0');
  if (!Number.isInteger(opt.samples) || opt.samples < 1) usage('--samples must be an integer >= 1');
  if (!(opt.tolerance >= 0)) usage('--tolerance must be a number >= 0');
  if (!(opt.timeoutMs > 0)) usage('--timeout-ms must be > 0');
  if (!(opt.imageTolerance >= 0 && opt.imageTolerance <= 1)) usage('--image-tolerance must be in [0, 1]');
}

let browser = null;
let launching = null;
let server = null;
let tmp = null;
let finishing = false;

function removeTmp() {
  if (tmp) fs.rmSync(tmp, { recursive: true, force: true });
  tmp = null;
}
process.on('exit', removeTmp);

async function cleanup() {
  removeTmp();
  // A launch still in flight is awaited (bounded by its own timeout) so that
  // the browser it brings up gets closed too.
  const b = browser || (launching ? await launching.catch(() => null) : null);
  const s = server;
  browser = launching = server = null;
  if (b) await b.close().catch(() => {});
  if (s) await s.close().catch(() => {});
}

/** Prints msg (if any), closes everything (at most 10 s), exits with code. */
async function finish(code, msg) {
  if (finishing) return;
  finishing = true;
  if (msg) console.log(msg);
  setTimeout(() => process.exit(code), 10000).unref();
  await cleanup();
  process.exit(code);
}

// Whole-run watchdog: whatever hangs, the run ends within timeoutMs.
const watchdog = setTimeout(() => finish(1, `error: timed out after ${opt.timeoutMs} ms`), opt.timeoutMs);
for (const sig of ['SIGINT', 'SIGTERM']) process.on(sig, () => finish(1, `error: interrupted by ${sig}`));

async function main() {
  const t0 = Date.now();

  // The decoded OBJ frame K and the sample indices.
  const files = listObjFrames(opt.frames);
  if (opt.frame >= files.length) throw new Error(`frame ${opt.frame} asked for but ${opt.frames} has ${files.length} .obj files`);
  const objFile = path.join(opt.frames, files[opt.frame]);
  const obj = readObjVertices(objFile);
  const V = obj.length / 3;
  if (V === 0) throw new Error(`${objFile} has no vertex`);
  const bbox = boundingBox(obj);
  const n = Math.min(opt.samples, V);
  const indices = [...new Set(Array.from({ length: n }, (_, j) => (n === 1 ? 0 : Math.round((j * (V - 1)) / (n - 1)))))];

  // The .glb in a temp dir, served with the page and three.
  tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'amrg-browser-'));
  fs.copyFileSync(opt.glb, path.join(tmp, 'model.glb'));
  server = await startServer({ dataDir: tmp, framesDir: opt.frames });

  launching = chromium.launch({
    executablePath: opt.chromium,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
    timeout: Math.min(30000, opt.timeoutMs),
  });
  browser = await launching;
  if (finishing) return [];
  const width = 960, height = 720;
  const page = await browser.newPage({ viewport: { width, height } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  page.on('console', (m) => {
    // SwiftShader's "GPU stall due to ReadPixels" notes are expected noise.
    if ((m.type() === 'error' || m.type() === 'warning') && !/GL Driver Message/.test(m.text())) {
      console.error(`[page ${m.type()}] ${m.text()}`);
    }
  });
  page.setDefaultTimeout(opt.timeoutMs);
  await page.goto(`${server.url}/page.html`, { waitUntil: 'load' });
  await page.waitForFunction(() => window.amrgReady === true, null, { timeout: 15000 }).catch(() => {
    throw new Error(`page did not start${pageErrors.length ? ': ' + pageErrors.join('; ') : ''}`);
  });
  const r = await page.evaluate((p) => window.amrgRun(p),
    { glbUrl: '/data/model.glb', objUrl: opt.compare ? `/frames/${encodeURIComponent(files[opt.frame])}` : null,
      frame: opt.frame, indices, isolate: opt.isolate, width, height });
  fs.mkdirSync(path.dirname(path.resolve(opt.png)), { recursive: true });
  await page.locator('canvas').screenshot({ path: opt.png });
  if (opt.referencePng && r.reference_png) {
    fs.writeFileSync(opt.referencePng, Buffer.from(r.reference_png.split(',')[1], 'base64'));
  }

  // Compare vertex i of the glTF (skinned, world) with vertex i of the OBJ.
  let maxErr = 0, maxAt = indices[0], sum = 0;
  indices.forEach((i, j) => {
    const d = Math.hypot(r.positions[3 * j] - obj[3 * i], r.positions[3 * j + 1] - obj[3 * i + 1],
                         r.positions[3 * j + 2] - obj[3 * i + 2]);
    if (!(d <= maxErr)) { maxErr = d; maxAt = i; } // NaN counts as the largest
    sum += d;
  });
  const share = bbox.diagonal > 0 ? maxErr / bbox.diagonal : maxErr;
  const result = {
    frame: opt.frame,
    time: r.time,
    vertices_compared: indices.length,
    max_error: maxErr,
    max_error_share_of_diagonal: share,
    png: opt.png,
    tolerance: opt.tolerance,
    max_error_vertex: maxAt,
    mean_error: sum / indices.length,
    obj: path.basename(objFile),
    obj_vertices: V,
    obj_diagonal: bbox.diagonal,
    gltf_vertices: r.mesh.position_count,
    segment: r.segment,
    fps: r.fps,
    clip_duration: r.clip.duration,
    animations: r.clip.animations,
    mesh_matrix_world_identity: r.mesh.matrix_world_identity,
    coverage: r.coverage,
    image_comparison: r.comparison,
    other_segments_drawn: r.other_segments.filter((s) => s.visible && s.extent > 1e-6 * bbox.diagonal && !opt.isolate).length,
    seconds: (Date.now() - t0) / 1000,
  };
  if (finishing) return [];
  console.log(JSON.stringify(result));

  const problems = [];
  if (!(share <= opt.tolerance)) {
    const j = indices.indexOf(maxAt);
    problems.push(`frame ${opt.frame}: max error ${maxErr.toPrecision(4)} = ${share.toPrecision(4)} of the diagonal > tolerance ${opt.tolerance}` +
      ` (vertex ${maxAt}: glTF ${r.positions.slice(3 * j, 3 * j + 3).map((x) => x.toFixed(5)).join(' ')}` +
      ` vs OBJ ${Array.from(obj.slice(3 * maxAt, 3 * maxAt + 3)).map((x) => x.toFixed(5)).join(' ')})`);
  }
  if (r.time > r.clip.duration + 1e-6) problems.push(`t = ${r.time} s is past the animation's end (${r.clip.duration} s)`);
  if (r.comparison) {
    const c = r.comparison;
    if (c.silhouette_mismatch > opt.imageTolerance || c.colour_mismatch > opt.imageTolerance) {
      problems.push(`frame ${opt.frame}: unlit renderings of the glTF and of ${path.basename(objFile)} differ: ` +
        `silhouette ${(100 * c.silhouette_mismatch).toFixed(2)}%, colour ${(100 * c.colour_mismatch).toFixed(2)}% of the pixels ` +
        `> ${(100 * opt.imageTolerance).toFixed(2)}% (mean colour glTF rgb(${c.mean_rgb[0]}) vs OBJ rgb(${c.mean_rgb[1]}))`);
    }
  }
  if (r.coverage < 0.002) problems.push(`the mesh covers only ${(100 * r.coverage).toFixed(3)}% of the rendering`);
  if (r.clip.animations !== 1) console.error(`warning: ${r.clip.animations} animations, the first one played`);
  if (r.segment.covering > 1) console.error(`warning: ${r.segment.covering} segments cover frame ${opt.frame}, ${r.segment.name} used`);
  for (const s of r.other_segments) {
    if (s.visible && s.extent > 1e-6 * bbox.diagonal && !opt.isolate) {
      console.error(`warning: segment ${s.name} is drawn at frame ${opt.frame} too (extent ${s.extent.toPrecision(4)})`);
    }
  }
  if (pageErrors.length) problems.push(`page errors: ${pageErrors.join('; ')}`);
  return problems;
}

let code = 0, msg = null;
try {
  const problems = await main();
  if (problems.length) { msg = `error: ${problems.join('; ')}`; code = 1; }
} catch (e) {
  msg = `error: ${String(e && e.message ? e.message : e).split('\n')[0]}`;
  code = 1;
}
clearTimeout(watchdog);
await finish(code, msg);

// Runs in headless Chromium (page.html). Exposes window.amrgRun(params):
// loads the .glb with three's GLTFLoader, finds the segment that covers the
// frame, poses the single animation at frame / fps with an AnimationMixer,
// returns the skinned positions of the requested vertices (as three renders
// them: world space) and renders the frame into the canvas.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OBJLoader } from 'three/addons/loaders/OBJLoader.js';
import { MTLLoader } from 'three/addons/loaders/MTLLoader.js';

const SEGMENT_NAME = /^amrg_segment_(\d+)$/;

function fail(msg) {
  throw new Error(msg);
}

function isIdentity(m, eps = 1e-12) {
  const id = new THREE.Matrix4();
  return m.elements.every((v, i) => Math.abs(v - id.elements[i]) <= eps);
}

// The decoded OBJ frame (with its mtllib / map_Kd, if any) as a Group.
async function loadObj(objUrl) {
  const text = await (await fetch(objUrl)).text();
  const dir = objUrl.slice(0, objUrl.lastIndexOf('/') + 1);
  const loader = new OBJLoader();
  const mtl = /^mtllib\s+(.+?)\s*$/m.exec(text);
  if (mtl) {
    const materials = await new MTLLoader().setPath(dir).loadAsync(mtl[1]).catch(() => null);
    if (materials) { materials.preload(); loader.setMaterials(materials); }
  }
  const group = loader.parse(text);
  // MTLLoader's textures load asynchronously: wait for their images.
  const maps = [];
  group.traverse((o) => {
    if (!o.isMesh) return;
    for (const m of Array.isArray(o.material) ? o.material : [o.material]) if (m?.map) maps.push(m.map);
  });
  const t0 = performance.now();
  const ready = (t) => t.image && (t.image.complete === undefined || t.image.complete) && t.image.width > 0;
  while (!maps.every(ready)) {
    if (performance.now() - t0 > 10000) fail(`texture of ${objUrl} did not load within 10 s`);
    await new Promise((r) => setTimeout(r, 20));
  }
  for (const t of maps) t.needsUpdate = true;
  return group;
}

// Unlit copy of a material: texture and vertex colours only, so that two
// renderings differ only where geometry, UVs or texture differ.
function unlit(material, geometry) {
  const m = Array.isArray(material) ? material[0] : material;
  return new THREE.MeshBasicMaterial({
    map: m?.map || null,
    color: 0xffffff, // material colours are not compared, textures and vertex colours are
    vertexColors: !!geometry.attributes.color,
    side: THREE.DoubleSide,
  });
}

const KEY = [255, 0, 255]; // clear colour of the comparison renderings

function readPixels(renderer, width, height) {
  const gl = renderer.getContext();
  const px = new Uint8Array(width * height * 4);
  gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, px);
  return px;
}

// Compares two renderings made with clear colour KEY.
function comparePixels(a, b) {
  const isKey = (p, i) => Math.abs(p[i] - KEY[0]) + Math.abs(p[i + 1] - KEY[1]) + Math.abs(p[i + 2] - KEY[2]) <= 6;
  let either = 0, both = 0, onlyOne = 0, differing = 0, sum = 0;
  const meanA = [0, 0, 0], meanB = [0, 0, 0];
  for (let i = 0; i < a.length; i += 4) {
    const ka = isKey(a, i), kb = isKey(b, i);
    if (ka && kb) continue;
    ++either;
    if (ka !== kb) { ++onlyOne; continue; }
    ++both;
    for (let k = 0; k < 3; ++k) { meanA[k] += a[i + k]; meanB[k] += b[i + k]; }
    const d = Math.max(Math.abs(a[i] - b[i]), Math.abs(a[i + 1] - b[i + 1]), Math.abs(a[i + 2] - b[i + 2]));
    sum += d;
    if (d > 64) ++differing;
  }
  return {
    pixels: either,
    silhouette_mismatch: either ? onlyOne / either : 0,
    colour_mismatch: both ? differing / both : 0,
    mean_abs_difference: both ? sum / both / 255 : 0,
    // mean sRGB colour (0..255) over the pixels both cover: glTF, OBJ
    mean_rgb: [meanA.map((x) => Math.round(both ? x / both : 0)), meanB.map((x) => Math.round(both ? x / both : 0))],
  };
}

async function run({ glbUrl, objUrl = null, frame, indices, isolate = false, width = 960, height = 720 }) {
  const gltf = await new GLTFLoader().loadAsync(glbUrl);
  const json = gltf.parser.json;

  const fps = json.scenes?.[0]?.extras?.amrg?.fps;
  if (typeof fps !== 'number' || !(fps > 0)) fail(`scenes[0].extras.amrg.fps is ${JSON.stringify(fps)}, not a positive number`);

  // Segments: the loaded objects named amrg_segment_<s> with node extras
  // {"amrg": {"first_frame", "frame_count"}} (GLTFLoader: node extras -> userData).
  const jsonSegments = (json.nodes || []).filter((n) => SEGMENT_NAME.test(n.name || '')).length;
  const segments = [];
  gltf.scene.traverse((o) => {
    const m = SEGMENT_NAME.exec(o.name);
    if (!m) return;
    const a = o.userData?.amrg;
    if (!a || !Number.isInteger(a.first_frame) || !Number.isInteger(a.frame_count)) {
      fail(`node ${o.name} has no extras.amrg {first_frame, frame_count} (userData ${JSON.stringify(o.userData)})`);
    }
    segments.push({ index: Number(m[1]), object: o, first: a.first_frame, count: a.frame_count });
  });
  if (segments.length === 0) fail('no node named amrg_segment_<s> in the scene');
  if (segments.length !== jsonSegments) fail(`${jsonSegments} amrg_segment_* nodes in the JSON but ${segments.length} in the loaded scene`);
  const covering = segments.filter((s) => s.first <= frame && frame < s.first + s.count);
  if (covering.length === 0) {
    fail(`no segment covers frame ${frame} (segments: ${segments.map((s) => `${s.object.name}=[${s.first},${s.first + s.count})`).join(' ')})`);
  }
  const seg = covering[0];

  const skinned = [];
  seg.object.traverse((o) => { if (o.isSkinnedMesh) skinned.push(o); });
  if (skinned.length !== 1) fail(`${seg.object.name} holds ${skinned.length} skinned meshes, expected 1`);
  const mesh = skinned[0];

  if (gltf.animations.length === 0) fail('the glTF has no animation');
  const clip = gltf.animations[0];
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const action = mixer.clipAction(clip);
  // LoopOnce + clamp: at t == duration (the last frame) a repeating action
  // would wrap around to t = 0.
  action.setLoop(THREE.LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
  const time = frame / fps;
  mixer.setTime(time);
  gltf.scene.updateMatrixWorld(true);
  mesh.skeleton.update();

  const pos = mesh.geometry.attributes.position;
  const positionCount = pos.count;
  const bad = indices.find((i) => i < 0 || i >= positionCount);
  if (bad !== undefined) fail(`vertex ${bad} requested but ${mesh.name} has ${positionCount} vertices`);

  // getVertexPosition gives the mesh-local position as the GPU computes it:
  // morph targets (the corrections) first, then the bone transform; the
  // renderer then applies matrixWorld. Compare what is drawn.
  const v = new THREE.Vector3();
  const skinnedAt = (i) => {
    mesh.getVertexPosition(i, v);
    return v.applyMatrix4(mesh.matrixWorld);
  };
  const positions = new Array(indices.length * 3);
  indices.forEach((i, j) => {
    skinnedAt(i);
    positions[3 * j] = v.x; positions[3 * j + 1] = v.y; positions[3 * j + 2] = v.z;
  });

  // Bounding box of the whole skinned segment at this frame, for the camera.
  const box = new THREE.Box3();
  for (let i = 0; i < positionCount; ++i) box.expandByPoint(skinnedAt(i));

  // Render: camera in front (+Z, Y up), framing the bounding sphere.
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(width, height);
  renderer.setClearColor(0xd8dce0, 1);
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  document.body.appendChild(renderer.domElement);

  const center = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
  const camera = new THREE.PerspectiveCamera(35, width / height, radius / 100, radius * 100);
  const fovY = THREE.MathUtils.degToRad(camera.fov);
  const fovMin = Math.min(fovY, 2 * Math.atan(Math.tan(fovY / 2) * camera.aspect));
  const dist = radius / Math.sin(fovMin / 2) * 1.05;
  camera.position.copy(center).add(new THREE.Vector3(0.35, 0.2, 1).normalize().multiplyScalar(dist));
  camera.lookAt(center);

  const scene = gltf.scene;
  scene.add(new THREE.HemisphereLight(0xffffff, 0x606070, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.copy(center).add(new THREE.Vector3(1, 2, 3).multiplyScalar(radius));
  sun.target.position.copy(center);
  scene.add(sun, sun.target);
  // Other segments at this time: a viewer draws them too, so they should be
  // collapsed (zero extent) or off. --isolate-segment hides them for the PNG.
  const others = [];
  for (const s of segments) {
    if (s === seg) continue;
    const b = new THREE.Box3();
    let visible = true;
    for (let o = s.object; o; o = o.parent) visible &&= o.visible;
    s.object.traverse((o) => {
      if (!o.isSkinnedMesh) return;
      const p = o.geometry.attributes.position;
      for (let i = 0; i < p.count; ++i) {
        o.getVertexPosition(i, v);
        b.expandByPoint(v.applyMatrix4(o.matrixWorld));
      }
    });
    const extent = b.isEmpty() ? 0 : b.getSize(new THREE.Vector3()).length();
    others.push({ name: s.object.name, visible, extent });
    if (isolate) s.object.visible = false;
  }

  // Unlit renderings of the glTF frame and of the decoded OBJ frame, same
  // camera: they must agree (geometry, UVs, texture, colours).
  let comparison = null, referencePng = null;
  if (objUrl) {
    const obj = await loadObj(objUrl);
    obj.traverse((o) => { if (o.isMesh) o.material = unlit(o.material, o.geometry); });
    const saved = [];
    scene.traverse((o) => { if (o.isLight) { saved.push([o, o.visible]); o.visible = false; } });
    const meshMaterial = mesh.material;
    mesh.material = unlit(meshMaterial, mesh.geometry);
    renderer.setClearColor(new THREE.Color().setRGB(KEY[0] / 255, KEY[1] / 255, KEY[2] / 255, THREE.SRGBColorSpace), 1);
    renderer.render(scene, camera);
    const a = readPixels(renderer, width, height);
    const objScene = new THREE.Scene();
    objScene.add(obj);
    renderer.render(objScene, camera);
    const b = readPixels(renderer, width, height);
    referencePng = renderer.domElement.toDataURL('image/png');
    comparison = comparePixels(a, b);
    mesh.material = meshMaterial;
    for (const [o, vis] of saved) o.visible = vis;
    renderer.setClearColor(0xd8dce0, 1);
  }

  renderer.render(scene, camera);

  // Share of pixels that are not the clear colour: the mesh must be visible.
  const px = readPixels(renderer, width, height);
  let covered = 0;
  for (let i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - 0xd8) + Math.abs(px[i + 1] - 0xdc) + Math.abs(px[i + 2] - 0xe0) > 6) ++covered;
  }

  return {
    fps,
    time,
    clip: { name: clip.name, duration: clip.duration, tracks: clip.tracks.length, animations: gltf.animations.length },
    segment: { name: seg.object.name, first_frame: seg.first, frame_count: seg.count, covering: covering.length, total: segments.length },
    mesh: { name: mesh.name, position_count: positionCount, bones: mesh.skeleton.bones.length,
            matrix_world_identity: isIdentity(mesh.matrixWorld), bind_matrix_identity: isIdentity(mesh.bindMatrix) },
    bbox: { min: box.min.toArray(), max: box.max.toArray() },
    other_segments: others,
    coverage: covered / (width * height),
    comparison,
    reference_png: referencePng,
    positions,
  };
}

window.amrgRun = run;
window.amrgReady = true;

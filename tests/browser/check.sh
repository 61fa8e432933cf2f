#!/usr/bin/env bash
# End-to-end check of `amrg-decode --gltf` in a real glTF consumer:
#   tests/browser/check.sh [BUILD_DIR]          (default: build/ of the repo)
#
# 0. harness self-test: make_fixture.mjs writes a skinned .glb with known
#    frames; skinned_positions.mjs must pass on it and fail on a perturbed copy;
# 1. BUILD/amrg-synth writes a small textured walking figure (24 frames,
#    ~3000 triangles) and a vertex-coloured one (12 frames, remeshed),
#    BUILD/amrg-encode encodes them, BUILD/amrg-decode writes each as OBJ
#    frames and as one .glb (--gltf);
# 2. validate.mjs: the Khronos glTF validator must report no error;
# 3. skinned_positions.mjs on the first, middle and last frame: three.js's
#    skinned positions must match the decoded OBJ frames (<= 1e-3 of the
#    bounding-box diagonal) and unlit renderings of the glTF and of the OBJ
#    frame (texture / vertex colours) must agree; then the coloured sequence's
#    middle frame. Kept in BUILD/: gltf_frame_<K>.png (the middle frame),
#    gltf_colours_frame_6.png (+ _obj.png, the OBJ's unlit rendering) and the
#    validator report gltf_validation.json.
#
# Needs /usr/bin/chromium (or CHROMIUM=...), node and tests/browser/node_modules
# (scripts/install-browser-deps.sh). Exit status non-zero on any failure; the
# last line is "browser: N passed, M failed".
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
BUILD="$(cd "${1:-$ROOT/build}" && pwd)"
CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
FRAMES="${AMRG_BROWSER_FRAMES:-24}"
TRIANGLES="${AMRG_BROWSER_TRIANGLES:-3000}"
FPS=25

for tool in amrg-synth amrg-encode amrg-decode; do
  [ -x "$BUILD/$tool" ] || { echo "error: $BUILD/$tool not built"; exit 1; }
done
[ -x "$CHROMIUM" ] || { echo "error: no chromium at $CHROMIUM (scripts/install-browser-deps.sh)"; exit 1; }
command -v node >/dev/null || { echo "error: node not found (scripts/install-browser-deps.sh)"; exit 1; }
for m in three playwright-core gltf-validator; do
  [ -d "$HERE/node_modules/$m" ] || { echo "error: tests/browser/node_modules/$m missing (scripts/install-browser-deps.sh)"; exit 1; }
done

T="$(mktemp -d "${TMPDIR:-/tmp}/amrg-browser-check.XXXXXX")"
trap 'rm -rf "$T"' EXIT
START=$SECONDS
LAST_OK=0
passed=0
failed=0

# step NAME CMD...: runs CMD with its output in $T/NAME.log (shown on failure),
# bounded by a timeout.
step() {
  local name="$1"; shift
  local t0=$SECONDS
  LAST_OK=0
  if timeout 300 "$@" >"$T/$name.log" 2>&1; then
    LAST_OK=1
    passed=$((passed + 1))
    echo "ok   $name ($((SECONDS - t0)) s)"
  else
    local rc=$?
    failed=$((failed + 1))
    echo "FAIL $name (exit $rc)"
    sed 's/^/     /' "$T/$name.log"
  fi
}
# expect_fail NAME CMD...: CMD must exit 1 (a detected mismatch), not 0 or a crash.
expect_fail() {
  local name="$1"; shift
  local rc=0
  timeout 120 "$@" >"$T/$name.log" 2>&1 || rc=$?
  if [ "$rc" = 1 ] && grep -q '^error: frame' "$T/$name.log"; then
    passed=$((passed + 1)); echo "ok   $name (mismatch detected)"
  else
    failed=$((failed + 1)); echo "FAIL $name (exit $rc, expected 1 with a mismatch)"
    sed 's/^/     /' "$T/$name.log"
  fi
}
# show_json NAME: a summary of skinned_positions.mjs's JSON line (after a pass;
# a failure has already shown the whole log).
show_json() {
  [ "$LAST_OK" = 1 ] || return 0
  grep -h '^{' "$T/$1.log" | node -e '
    const r = JSON.parse(require("fs").readFileSync(0, "utf8"));
    const c = r.image_comparison || {};
    console.log(`     frame ${r.frame} (t = ${r.time.toFixed(4)} s, ${r.segment.name}): ${r.vertices_compared} vertices, ` +
      `max error ${r.max_error.toExponential(2)} = ${r.max_error_share_of_diagonal.toExponential(2)} of the diagonal; ` +
      `unlit image vs OBJ: silhouette ${(100 * c.silhouette_mismatch).toFixed(2)}%, colour ${(100 * c.colour_mismatch).toFixed(2)}%; ` +
      `${r.seconds.toFixed(1)} s`);' || true
}

SP=(node "$HERE/skinned_positions.mjs" --chromium "$CHROMIUM")

# 0. The harness on a fixture with known answers.
# (30 fps: float32(6 / 30) > 6 / 30, the segment switch must not sit on a key.)
step fixture node "$HERE/make_fixture.mjs" "$T/fixture" --frames 12 --fps 30
node "$HERE/make_fixture.mjs" "$T/fixture_bad" --frames 12 --fps 30 --perturb >/dev/null
node "$HERE/make_fixture.mjs" "$T/fixture_flip" --frames 12 --fps 30 --flip-v >/dev/null
step fixture-validate node "$HERE/validate.mjs" "$T/fixture/fixture.glb"
step fixture-positions "${SP[@]}" --glb "$T/fixture/fixture.glb" --frames "$T/fixture/frames" \
  --frame 6 --png "$T/fixture.png" --samples 400 --tolerance 1e-5
expect_fail fixture-perturbed "${SP[@]}" --glb "$T/fixture/fixture.glb" --frames "$T/fixture_bad/frames" \
  --frame 4 --png "$T/fixture_bad.png" --samples 400
expect_fail fixture-flipped-uv "${SP[@]}" --glb "$T/fixture_flip/fixture.glb" --frames "$T/fixture/frames" \
  --frame 4 --png "$T/fixture_flip.png"

# 1. A sequence through the codec, decoded both ways.
step synth "$BUILD/amrg-synth" -q --frames "$FRAMES" --triangles "$TRIANGLES" --texture --texture-size 256 \
  --fps "$FPS" "$T/in"
step encode "$BUILD/amrg-encode" -q --fps "$FPS" -o "$T/seq.amrg" "$T/in"
step decode-obj "$BUILD/amrg-decode" -q -o "$T/obj" "$T/seq.amrg"
step decode-gltf "$BUILD/amrg-decode" -q --gltf "$T/seq.glb" "$T/seq.amrg"
# ... and one with per-vertex colours (no texture), remeshed every frame.
step synth-colours "$BUILD/amrg-synth" -q --frames 12 --triangles "$TRIANGLES" --colors --remesh --fps "$FPS" "$T/in_c"
step encode-colours "$BUILD/amrg-encode" -q --fps "$FPS" -o "$T/seq_c.amrg" "$T/in_c"
step decode-colours "$BUILD/amrg-decode" -q -o "$T/obj_c" --gltf "$T/seq_c.glb" "$T/seq_c.amrg"
if [ "$failed" != 0 ]; then
  echo "browser: $passed passed, $failed failed"
  exit 1
fi

# 2. The Khronos validator.
step validate node "$HERE/validate.mjs" --json "$BUILD/gltf_validation.json" "$T/seq.glb" "$T/seq_c.glb"
sed 's/^/     /' "$T/validate.log"

# 3. three.js in headless Chromium: first, middle, last frame, and where the
#    sequence has several segments the last frame of one and the first of the
#    next (at most two boundaries).
N="$(find "$T/obj" -maxdepth 1 -name '*.obj' | wc -l)"
MID=$((N / 2))
BOUNDARIES="$(node "$HERE/lib/segments.mjs" "$T/seq.glb" | head -n 2 | tr '\n' ' ')"
echo "     segments start at frames: $(node "$HERE/lib/segments.mjs" --all "$T/seq.glb" | tr '\n' ' ')"
FRAMES_TO_CHECK="$(for k in 0 "$MID" $((N - 1)); do echo "$k"; done; for b in $BOUNDARIES; do echo $((b - 1)); echo "$b"; done)"
FRAMES_TO_CHECK="$(echo "$FRAMES_TO_CHECK" | sort -n | uniq | tr '\n' ' ')"
for K in $FRAMES_TO_CHECK; do
  png="$T/frame_$K.png"
  [ "$K" = "$MID" ] && png="$BUILD/gltf_frame_$K.png"
  step "positions-frame-$K" "${SP[@]}" --glb "$T/seq.glb" --frames "$T/obj" --frame "$K" --png "$png" --samples 64
  show_json "positions-frame-$K"
done

# The coloured sequence: its middle frame (COLOR_0 against the OBJ colours).
KC=6
step "colours-frame-$KC" "${SP[@]}" --glb "$T/seq_c.glb" --frames "$T/obj_c" --frame "$KC" \
  --png "$BUILD/gltf_colours_frame_$KC.png" --reference-png "$BUILD/gltf_colours_frame_${KC}_obj.png"
show_json "colours-frame-$KC"

echo "browser check: $((SECONDS - START)) s; validator report $BUILD/gltf_validation.json, rendering $BUILD/gltf_frame_$MID.png"
echo "browser: $passed passed, $failed failed"
[ "$failed" = 0 ]

#!/usr/bin/env bash
# The README's pictures of the viewer, taken by its scripted mode in a window on an X server
# (DISPLAY, else an Xvfb started here) with whatever Vulkan device wgpu finds (lavapipe
# here): the panel beside the subject (the built-in scene, and CesiumMan under park.hdr),
# and a turntable recorded by the viewer (`record`) as a strip of its frames
# (docs/gallery/viewer.png, viewer_cesium_man.png, turntable.png). Needs the test data
# ($PEMLIGHT_DATA, docs/data.md); composes the strip with the pinned Pillow of
# scripts/gallery.sh's venv. The dev build is enough: lavapipe's own code does the work.
set -euo pipefail
cd "$(dirname "$0")/.."
data="${PEMLIGHT_DATA:-../shared/data}"
for f in mesh/CesiumMan.glb mesh/teapot.obj env/park.hdr env/studio.hdr; do
  [[ -f "$data/$f" ]] || { echo "error: $data/$f not found (set PEMLIGHT_DATA)" >&2; exit 2; }
done
venv=scripts/gallery/.venv
if [[ ! -x "$venv/bin/python" ]]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q -r scripts/gallery/requirements.txt
fi
# PEMLIGHT_BIN names a pemlight binary to use instead of building one.
bin="${PEMLIGHT_BIN:-}"
if [ -z "$bin" ]; then
  cargo build -p pemlight
  bin="${CARGO_TARGET_DIR:-target}/debug/pemlight"
fi
tmp="$(mktemp -d)"
xvfb_pid=""
trap 'rm -rf "$tmp"; [ -z "$xvfb_pid" ] || kill "$xvfb_pid" 2>/dev/null || true' EXIT
if [ -z "${DISPLAY:-}" ]; then
  n=90
  while [ -e "/tmp/.X11-unix/X$n" ] || [ -e "/tmp/.X$n-lock" ]; do n=$((n + 1)); done
  Xvfb ":$n" -screen 0 1920x1080x24 -nolisten tcp >/dev/null 2>&1 &
  xvfb_pid=$!
  for _ in $(seq 1 100); do [ -e "/tmp/.X11-unix/X$n" ] && break; sleep 0.1; done
  export DISPLAY=":$n"
fi
mkdir -p docs/gallery
view() { # script-text flags...
  local text=$1; shift
  printf '%b' "$text" >"$tmp/script.txt"
  "$bin" view "$@" --script "$tmp/script.txt" 2>/dev/null
}

# The panel beside the subject: the built-in scene in a 640×360 window.
view "wait-refined\ncapture $tmp/viewer.png\nquit\n" \
  --size 640x360 --lights 16 --shadow-map 256
cp "$tmp/viewer.png" docs/gallery/viewer.png
echo "wrote docs/gallery/viewer.png"

# CesiumMan under park.hdr, at 0.8 s of the walk, in a 960×540 window.
view "time 0.8\nwait-refined\ncapture $tmp/cesium.png\nquit\n" \
  --mesh "$data/mesh/CesiumMan.glb" --env "$data/env/park.hdr" --size 960x540 \
  --lights 16 --shadow-map 256
cp "$tmp/cesium.png" docs/gallery/viewer_cesium_man.png
echo "wrote docs/gallery/viewer_cesium_man.png"

# A turntable of a glossy teapot under studio.hdr recorded by the viewer (panel hidden, the
# view the whole 240×180 window): six frames, one revolution, as a strip.
view "panel closed\nwait-refined\nrecord $tmp/turntable.gif camera 6 1\nquit\n" \
  --mesh "$data/mesh/teapot.obj" --env "$data/env/studio.hdr" --gloss 0.9 --size 240x180 \
  --lights 16 --shadow-map 256
panels=()
for k in 0 1 2 3 4 5; do
  panels+=("$((k * 60))°=$tmp/turntable.gif#$k")
done
"$venv/bin/python" scripts/gallery/compose.py docs/gallery/turntable.png \
  "A turntable recorded by pemlight view (record camera 6 1): teapot, studio.hdr, N = 16" \
  "${panels[@]}"
echo "wrote docs/gallery/turntable.png"

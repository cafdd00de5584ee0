#!/usr/bin/env bash
# The README's gallery: the Stanford dragon and a garment under the park environment with
# --shadows regions|paper|none|ao|lights side by side (the default method first), a strip of an animated figure, and the default method beside the reference
# (docs/gallery/*.png). Needs the test data (the
# data folder given by $PEMLIGHT_DATA, docs/data.md); creates its own venv
# (scripts/gallery/.venv) with the pinned Pillow that composes the panels.
#
#   bash scripts/gallery.sh                 every picture
#   bash scripts/gallery.sh materials walk  only the sections named (shadows, walk,
#                                           against_reference, materials)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${PEMLIGHT_DATA:-../shared/data}"
for f in mesh/dragon_vrip_res3.ply mesh/polo.obj mesh/CesiumMan.glb env/park.hdr; do
  [[ -f "$data/$f" ]] || { echo "error: $data/$f not found (set PEMLIGHT_DATA)" >&2; exit 2; }
done
venv=scripts/gallery/.venv
if [[ ! -x "$venv/bin/python" ]]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q -r scripts/gallery/requirements.txt
fi
cargo build --release -p pemlight
bin=target/release/pemlight
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir -p docs/gallery
sections=("$@")
[[ ${#sections[@]} -gt 0 ]] || sections=(shadows walk against_reference materials)
for s in "${sections[@]}"; do
  case "$s" in
    shadows | walk | against_reference | materials) ;;
    *) echo "error: gallery section '$s' unknown (shadows, walk, against_reference, materials)" >&2; exit 2 ;;
  esac
done
wants() { [[ " ${sections[*]} " == *" $1 "* ]]; }
render() { # name mesh size extra...
  local name=$1 mesh=$2 size=$3; shift 3
  local panels=()
  for s in regions paper none ao lights; do
    "$bin" render --mesh "$data/$mesh" --env "$data/env/park.hdr" --lights 64 --size "$size" \
      --shadows "$s" "$@" --out "$tmp/${name}_$s.png" --json "$tmp/${name}_$s.json" 2>/dev/null
    panels+=("--shadows $s=$tmp/${name}_$s.png")
  done
  "$venv/bin/python" scripts/gallery/compose.py "docs/gallery/$name.png" \
    "$name, park.hdr, N = 64, $* (lavapipe)" "${panels[@]}"
  echo "wrote docs/gallery/$name.png"
}
if wants shadows; then
  render dragon mesh/dragon_vrip_res3.ply 480x300 --gloss 0.95
  render polo mesh/polo.obj 300x340 --gloss 0.95
fi

if wants walk; then
# An animated figure: CesiumMan's walk under park.hdr, six frames a third of a second apart
# (skinned on the GPU, shadow maps refitted every frame), as one strip.
"$bin" render --mesh "$data/mesh/CesiumMan.glb" --env "$data/env/park.hdr" --lights 64 \
  --size 160x200 --frames 6 --fps 3 --quiet --out "$tmp/walk_%d.png" 2>/dev/null
panels=()
for k in 0 1 2 3 4 5; do
  panels+=("$(awk "BEGIN { printf \"%.2f\", $k / 3 }") s=$tmp/walk_$k.png")
done
"$venv/bin/python" scripts/gallery/compose.py docs/gallery/cesium_man_walk.png \
  "CesiumMan walking, park.hdr, N = 64, skinned on the GPU (lavapipe)" "${panels[@]}"
echo "wrote docs/gallery/cesium_man_walk.png"
fi

if wants against_reference; then
# The default method beside the reference and the paper's pipeline: dragon and teapot under
# both environments at g = 0, 0.9 and 1 (an eval run; its grid is the picture).
"$bin" eval --scenes dragon,teapot --envs sunny,studio --gloss 0,0.9,1 \
  --methods regions64,paper64,lights --thumb 120 --out "$tmp/against_reference" --quiet
cp "$tmp/against_reference/grid.png" docs/gallery/against_reference.png
echo "wrote docs/gallery/against_reference.png"
fi

if wants materials; then
# glTF materials beside the reference: CesiumMan and the Fox (base-colour textures), the
# fabric t-shirt (glTF model with sheen and a woven normal texture, scenes/fabric_tshirt.toml,
# which finds the t-shirt in ../shared/data), the reference (box filter, 256 spp) first, the
# default method second.
materials() { # name scene-flags...
  local name=$1; shift
  "$bin" reference "$@" --spp 256 --out "$tmp/${name}_ref.exr" --quiet 2>/dev/null
  "$bin" render "$@" --lights 64 --out "$tmp/${name}_regions.png" 2>/dev/null
  "$bin" compare "$tmp/${name}_ref.exr" "$tmp/${name}_regions.exr" --json "$tmp/${name}.json" \
    >/dev/null
  flip=$(python3 -c "import json,sys; print('%.3f' % json.load(open(sys.argv[1]))['flip'])" \
    "$tmp/${name}.json")
  panels+=("$name: reference=$tmp/${name}_ref.png" "regions64, FLIP $flip=$tmp/${name}_regions.png")
}
panels=()
materials cesium --mesh "$data/mesh/CesiumMan.glb" --env "$data/env/park.hdr" --size 200x260
materials fox --mesh "$data/mesh/Fox.glb" --env "$data/env/park.hdr" --size 260x200
materials fabric --scene scenes/fabric_tshirt.toml --env "$data/env/studio.hdr" --size 240x240
"$venv/bin/python" scripts/gallery/compose.py docs/gallery/materials.png \
  "glTF materials: reference (256 spp) and the default method, N = 64 (lavapipe)" "${panels[@]}"
echo "wrote docs/gallery/materials.png"
fi

#!/usr/bin/env bash
# Quick start: install what is missing, build pemlight, and run its main job on the built-in
# default scene (a glossy trefoil knot over a ground plane under the procedural environment).
# Results go to ./out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
mkdir -p out
cargo build --release -p pemlight
bin=target/release/pemlight
"$bin" render --out out/render.png --json out/render_stats.json
"$bin" lights --env default --lights 64 --json out/lights.json --png out/lights.png
echo "wrote out/render.png (+ .exr, render_stats.json) and out/lights.png (+ lights.json)"

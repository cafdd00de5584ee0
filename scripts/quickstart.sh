#!/usr/bin/env bash
# Quick start: install what is missing, build pemlight, and run its main job on the built-in
# default scene. Results go to ./out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
mkdir -p out
cargo run --release -p pemlight -- lights --env default --lights 64 \
  --json out/lights.json --png out/lights.png
echo "wrote out/lights.json and out/lights.png"

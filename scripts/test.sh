#!/usr/bin/env bash
# The whole test suite: tests the install step against fake folders, installs what is
# missing (the software Vulkan driver when there is no GPU driver), runs every test of the
# workspace, then the independent validation of the
# CPU reference renderer against Mitsuba 3 (its own Python venv with pinned packages).
# GPU tests are required to find an adapter here (PEMLIGHT_REQUIRE_GPU=1), so a missing
# driver fails instead of skipping.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/tests/install-deps.sh
bash scripts/install-deps.sh
export PEMLIGHT_REQUIRE_GPU=1
export PEMLIGHT_DATA="${PEMLIGHT_DATA:-$(pwd)/../shared/data}"
# Tests that skip for lack of data append a line to this log (docs/data.md); the run's last
# lines say how many and which (also when a test fails).
PEMLIGHT_SKIP_LOG="$(mktemp "${TMPDIR:-/tmp}/pemlight-skips.XXXXXX")"
export PEMLIGHT_SKIP_LOG
trap 'bash scripts/skip-summary.sh "$PEMLIGHT_SKIP_LOG"; rm -f "$PEMLIGHT_SKIP_LOG"' EXIT
cargo test --workspace --no-fail-fast "$@"
bash validation/mitsuba/run.sh "${CARGO_TARGET_DIR:-target}/debug/pemlight"

#!/usr/bin/env bash
# The whole test suite: tests the install step against fake folders, installs what is
# missing (the software Vulkan driver when there is no GPU driver), checks formatting and
# lints, runs every test of the workspace, then the independent validation of the
# CPU reference renderer against Mitsuba 3 (its own Python venv with pinned packages).
# GPU tests are required to find an adapter here (PEMLIGHT_REQUIRE_GPU=1), so a missing
# driver fails instead of skipping; likewise the viewer's tests and an X server (Xvfb).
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
xvfb_pid=""
run_dir=""
trap 'bash scripts/skip-summary.sh "$PEMLIGHT_SKIP_LOG"; rm -f "$PEMLIGHT_SKIP_LOG"; [ -z "$xvfb_pid" ] || kill "$xvfb_pid" 2>/dev/null || true; [ -z "$run_dir" ] || rm -rf "$run_dir"' EXIT
# Mesa's Vulkan device-select layer prints "error: XDG_RUNTIME_DIR is invalid or not set"
# on every device it opens when there is no valid runtime folder. `pemlight` gives itself a
# private one (crates/cli/src/main.rs); the test binaries get one here, made 0700 by mktemp.
if [ -z "${XDG_RUNTIME_DIR:-}" ] || [ ! -d "$XDG_RUNTIME_DIR" ]; then
  run_dir="$(mktemp -d "${TMPDIR:-/tmp}/pemlight-run.XXXXXX")"
  export XDG_RUNTIME_DIR="$run_dir"
fi
# The viewer's tests open a window (crates/cli/tests/view_xvfb.rs): they are required to find
# an X server here, and without a display the run starts a virtual one (Xvfb, installed by
# scripts/install-deps.sh) on the first free display number, stopped when the run ends.
export PEMLIGHT_REQUIRE_DISPLAY=1
if [ -z "${DISPLAY:-}" ]; then
  n=90
  while [ -e "/tmp/.X11-unix/X$n" ] || [ -e "/tmp/.X$n-lock" ]; do n=$((n + 1)); done
  Xvfb ":$n" -screen 0 1920x1080x24 -nolisten tcp >/dev/null 2>&1 &
  xvfb_pid=$!
  for _ in $(seq 1 100); do
    [ -e "/tmp/.X11-unix/X$n" ] && break
    sleep 0.1
  done
  [ -e "/tmp/.X11-unix/X$n" ] || { echo "pemlight: Xvfb :$n did not start" >&2; exit 1; }
  export DISPLAY=":$n"
  echo "pemlight: no DISPLAY; the viewer's tests run on Xvfb $DISPLAY" >&2
fi
# Formatting and lints are part of the suite: unformatted code or a clippy warning fails it.
# (rustfmt and clippy come with rustup's default profile; a toolchain without them cannot
# get them from the package registries, so the step says so and goes on.)
if cargo fmt --version >/dev/null 2>&1; then
  cargo fmt --all -- --check
else
  echo "pemlight: rustfmt is not installed; formatting not checked" >&2
fi
if cargo clippy --version >/dev/null 2>&1; then
  cargo clippy --workspace --all-targets -- -D warnings
else
  echo "pemlight: clippy is not installed; lints not checked" >&2
fi
cargo test --workspace --no-fail-fast "$@"
# Fuzz smoke: every loader's target on an instrumented build of its own, two at a time; a
# crash, a hang or an allocation over the budget fails the suite (README "Fuzzing").
if [ "${PEMLIGHT_FUZZ_SECONDS:-10}" != 0 ]; then
  bash scripts/fuzz.sh "${PEMLIGHT_FUZZ_SECONDS:-10}"
fi
bash validation/mitsuba/run.sh "${CARGO_TARGET_DIR:-target}/debug/pemlight"

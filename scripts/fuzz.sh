#!/usr/bin/env bash
# Coverage-guided fuzzing of every loader (fuzz/, `pemlight-fuzz`), on stable Rust with
# nothing but rustc: builds the harness with LLVM's SanitizerCoverage (inline 8-bit counters; the
# callbacks are in the harness itself), then runs each target for SECONDS, JOBS at a time.
# Fails on any finding: a panic or a crash, a run over the time limit, an allocation over the
# budget (the input is saved under fuzz/artifacts/, the log says which file).
#
#   bash scripts/fuzz.sh [SECONDS] [TARGET...]     # default: 60 s, every target
#
# Environment: PEMLIGHT_FUZZ_JOBS (2) targets at a time; PEMLIGHT_FUZZ_CORPUS=DIR keeps each
# target's new inputs in DIR/TARGET and starts from them next time (long runs);
# PEMLIGHT_FUZZ_ARGS extra options of `pemlight-fuzz run` (--max-len, --budget-mib, --hang-ms,
# --mutator bytes for the byte-level mutator alone, --keep-going to record every distinct
# panic of a long run instead of stopping at the first).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
jobs="${PEMLIGHT_FUZZ_JOBS:-2}"
host="$(rustc -vV | sed -n 's/^host: //p')"
target_dir="${CARGO_TARGET_DIR:-target}/fuzz"
# An explicit --target keeps the instrumentation off build scripts and proc macros (which
# run inside the compiler, where the coverage callbacks do not exist).
RUSTFLAGS="-C passes=sancov-module -C llvm-args=-sanitizer-coverage-level=3 \
-C llvm-args=-sanitizer-coverage-inline-8bit-counters" \
  cargo build --quiet -p pemlight-fuzz --profile fuzz --target "$host" --target-dir "$target_dir"
bin="$target_dir/$host/fuzz/pemlight-fuzz"
if [ "$#" -gt 0 ]; then targets=("$@"); else mapfile -t targets < <("$bin" targets); fi
logs="$(mktemp -d "${TMPDIR:-/tmp}/pemlight-fuzz.XXXXXX")"
trap 'rm -rf "$logs"' EXIT
run_one() {
  local t="$1" corpus=()
  if [ -n "${PEMLIGHT_FUZZ_CORPUS:-}" ]; then corpus=(--corpus "$PEMLIGHT_FUZZ_CORPUS/$t"); fi
  # shellcheck disable=SC2086
  if "$bin" run "$t" --seconds "$seconds" "${corpus[@]}" ${PEMLIGHT_FUZZ_ARGS:-} \
      >"$logs/$t.out" 2>"$logs/$t.err"; then
    echo 0 >"$logs/$t.rc"
  else
    echo $? >"$logs/$t.rc"
  fi
}
echo "pemlight: fuzzing ${targets[*]} for $seconds s each, $jobs at a time"
running=0
for t in "${targets[@]}"; do
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
done
wait || true
failed=0
for t in "${targets[@]}"; do
  rc="$(cat "$logs/$t.rc" 2>/dev/null || echo missing)"
  if [ "$rc" = 0 ]; then
    cat "$logs/$t.out"
  else
    failed=1
    echo "pemlight-fuzz $t: FAILED (exit $rc)" >&2
    cat "$logs/$t.out" >&2
    grep -v '^pemlight-fuzz [a-z-]*: [0-9]* runs,' "$logs/$t.err" | grep -v '^ ' | tail -20 >&2 || true
  fi
done
exit "$failed"

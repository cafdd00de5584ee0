#!/usr/bin/env bash
# Entry point of the Mitsuba 3 validation, for scripts/test.sh and CI:
#   bash validation/mitsuba/run.sh [PEMLIGHT_BINARY] [run_agreement.py options…]
# 1. makes the pinned venv (setup_venv.sh; installs Debian's libllvm19 when missing),
# 2. runs the validation's own tests (the Phong and glTF plugins and the render harness against
#    known answers: test_phong.py, test_gltf.py, test_scenes.py),
# 3. runs run_agreement.py: Mitsuba against `pemlight reference` on six cases; without a
#    binary argument it builds pemlight with `cargo build -p pemlight` (debug) and uses
#    target/debug/pemlight (honouring CARGO_TARGET_DIR).
# Writes out/mitsuba/ (images, summary.json). Exit status: 0 agreement, 1 disagreement or a
# failing self-test, 2 could not run.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"
bash "$here/setup_venv.sh"
py="$here/.venv/bin/python"
export PYTHONDONTWRITEBYTECODE=1

bin_args=()
if [ $# -gt 0 ] && [[ "$1" != -* ]]; then
  bin_args=(--pemlight "$1")
  shift
fi

echo "mitsuba validation: self-tests (test_phong.py, test_gltf.py, test_scenes.py)" >&2
"$py" -m pytest -q -p no:cacheprovider "$here"
echo "mitsuba validation: agreement with pemlight reference" >&2
"$py" "$here/run_agreement.py" "${bin_args[@]}" --out "$root/out/mitsuba" "$@"

#!/usr/bin/env bash
# The summary of the tests that skipped for lack of test data: reads the skip log that the
# data tests append to (PEMLIGHT_SKIP_LOG, lines "<crate>::<test>: <reason>") and prints how
# many tests skipped and which. scripts/test.sh prints it as the run's last lines.
set -euo pipefail
log=${1:?usage: skip-summary.sh SKIP_LOG}
tests=()
if [[ -s $log ]]; then
  mapfile -t tests < <(sed 's/: .*//' "$log" | sort -u)
fi
if [[ ${#tests[@]} -eq 0 ]]; then
  echo "data tests: none skipped (data folder ${PEMLIGHT_DATA:-unset})"
  exit 0
fi
echo "data tests: ${#tests[@]} skipped for lack of test data (PEMLIGHT_DATA=${PEMLIGHT_DATA:-unset};"
echo "  get the data with scripts/data.sh, see docs/data.md; PEMLIGHT_REQUIRE_DATA=1 fails instead):"
for t in "${tests[@]}"; do
  # The first reason logged for the test.
  echo "  $t: $(grep -m1 -F "$t: " "$log" | cut -d' ' -f2-)"
done

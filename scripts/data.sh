#!/usr/bin/env bash
# The test data (docs/data.md): check an existing data folder, or fetch the files from their
# public sources. The list of files, their SHA-256 and their sources is
# scripts/data-manifest.tsv (path, sha256, use, source URL or "-").
#
#   bash scripts/data.sh check [DIR]   verify DIR (default $PEMLIGHT_DATA) against the checksums
#   bash scripts/data.sh fetch DIR     download what DIR lacks, verify, then check DIR
#
# check reports every file as ok, MISSING or MISMATCH. Exit status: 0 when every file is
# present with its checksum; 1 when a present file has another checksum, or a file the tests
# read (use = test) is missing; 2 on bad usage. A missing "extra" file (in the data folder but
# read by nothing in the repository) is reported and does not fail.
#
# fetch needs curl and network access to raw.githubusercontent.com and dl.polyhaven.org. It
# never overwrites a file that is already there: a file with the right checksum is kept, one
# with another checksum is reported (remove it to fetch it again). Each download goes to a
# temporary name beside its target and is moved into place only when its checksum matches;
# a download with another checksum is kept as NAME.mismatch for inspection. Files with no
# public source (use "-") are listed for the user to provide. It ends with a full check.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
manifest="$root/scripts/data-manifest.tsv"

usage() {
  sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

sha256() { sha256sum "$1" | cut -d' ' -f1; }

# The manifest's rows, without comments: path, sha256, use, url (tab-separated).
rows() { grep -v '^#' "$manifest" | grep -v '^[[:space:]]*$'; }

check() {
  local dir=$1 path sum use url got
  local ok=0 mismatch=0 missing_test=0 missing_extra=0
  if [[ ! -d "$dir" ]]; then
    echo "error: data folder $dir does not exist (set PEMLIGHT_DATA or give DIR)" >&2
    return 1
  fi
  echo "checking $dir against $(rows | wc -l) files of scripts/data-manifest.tsv"
  while IFS=$'\t' read -r path sum use url; do
    if [[ ! -f "$dir/$path" ]]; then
      if [[ $use == test ]]; then
        echo "MISSING   $path (read by the tests, eval, bench or gallery)"
        missing_test=$((missing_test + 1))
      else
        echo "missing   $path (extra: read by nothing in the repository)"
        missing_extra=$((missing_extra + 1))
      fi
      continue
    fi
    got="$(sha256 "$dir/$path")"
    if [[ $got == "$sum" ]]; then
      ok=$((ok + 1))
    else
      echo "MISMATCH  $path: sha256 $got, expected $sum"
      mismatch=$((mismatch + 1))
    fi
  done < <(rows)
  echo "$ok ok, $mismatch mismatched, $missing_test missing (tests), $missing_extra missing (extra)"
  [[ $mismatch -eq 0 && $missing_test -eq 0 ]]
}

fetch() {
  local dir=$1 path sum use url tmp got failed=0 unavailable=()
  command -v curl >/dev/null || { echo "error: fetch needs curl" >&2; return 1; }
  mkdir -p "$dir"
  while IFS=$'\t' read -r path sum use url; do
    if [[ -f "$dir/$path" ]]; then
      if [[ "$(sha256 "$dir/$path")" == "$sum" ]]; then
        echo "have      $path"
      else
        echo "MISMATCH  $path is there with another checksum: kept; remove it to fetch it again"
        failed=1
      fi
      continue
    fi
    if [[ $url == - ]]; then
      unavailable+=("$path ($use)")
      continue
    fi
    mkdir -p "$(dirname "$dir/$path")"
    tmp="$dir/$path.download.$$"
    echo "fetching  $path  <- $url"
    if ! curl -fsSL --retry 3 --connect-timeout 20 -o "$tmp" "$url"; then
      echo "FAILED    $path: download failed"
      rm -f "$tmp"
      failed=1
      continue
    fi
    got="$(sha256 "$tmp")"
    if [[ $got == "$sum" ]]; then
      mv "$tmp" "$dir/$path"
    else
      mv "$tmp" "$dir/$path.mismatch"
      echo "MISMATCH  $path: the source now serves sha256 $got, expected $sum;"
      echo "          kept as $path.mismatch (the source may have changed the file)"
      failed=1
    fi
  done < <(rows)
  if [[ ${#unavailable[@]} -gt 0 ]]; then
    echo "no public source for ${#unavailable[@]} files (docs/data.md says what they are):"
    printf '          %s\n' "${unavailable[@]}"
  fi
  echo
  check "$dir" || failed=1
  return $failed
}

[[ $# -ge 1 ]] || usage
mode=$1
shift
case $mode in
  check)
    [[ $# -le 1 ]] || usage
    dir="${1:-${PEMLIGHT_DATA:-}}"
    [[ -n $dir ]] || { echo "error: give DIR or set PEMLIGHT_DATA" >&2; exit 2; }
    check "$dir"
    ;;
  fetch)
    [[ $# -eq 1 ]] || usage
    fetch "$1"
    ;;
  *) usage ;;
esac

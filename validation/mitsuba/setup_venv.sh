#!/usr/bin/env bash
# Creates validation/mitsuba/.venv with the pinned packages of requirements.txt (Mitsuba 3,
# Dr.Jit, numpy, pytest) from PyPI, and makes sure Dr.Jit's LLVM backend has Debian's
# libllvm19 (installed with apt-get as root or with sudo when missing; without it the
# validation falls back to Mitsuba's scalar_rgb variant, see variant.py).
#
# Idempotent and quick when everything is there: the venv is rebuilt only when it is missing
# or requirements.txt changed since it was made (a stamp file keeps a copy).
# Environment: PYTHON (interpreter to build the venv with, default python3),
# PEMLIGHT_NO_APT=1 (never call apt-get).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv"
stamp="$venv/.requirements.txt"
python="${PYTHON:-python3}"

if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$stamp" "$here/requirements.txt"; then
  :
else
  echo "mitsuba validation: creating $venv" >&2
  rm -rf "$venv"
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt"
  cp "$here/requirements.txt" "$stamp"
fi

# Debian's libLLVM 19 for the llvm_ad_rgb variant (variant.py points Dr.Jit at it).
have_llvm19() { /sbin/ldconfig -p 2>/dev/null | grep -q 'libLLVM\(-19\.so\|\.so\.19\)'; }
if [ "${PEMLIGHT_NO_APT:-0}" != 1 ] && ! have_llvm19 && command -v apt-get >/dev/null 2>&1; then
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
      sudo="sudo -n"
    else
      echo "mitsuba validation: libllvm19 missing and neither root nor sudo: scalar_rgb fallback" >&2
      exit 0
    fi
  fi
  echo "mitsuba validation: installing libllvm19 for Mitsuba's llvm_ad_rgb variant" >&2
  export DEBIAN_FRONTEND=noninteractive
  if ! { $sudo apt-get update -qq && $sudo apt-get install -y -qq --no-install-recommends libllvm19; } >&2; then
    echo "mitsuba validation: could not install libllvm19: scalar_rgb fallback" >&2
  fi
fi

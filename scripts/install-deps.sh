#!/usr/bin/env bash
# Installs what pemlight needs on a fresh Debian 12 machine that already has Rust:
# the Vulkan loader, and Mesa's software Vulkan driver (lavapipe) when no Vulkan driver is
# present, so that everything runs without a GPU. Idempotent: installs nothing that is there.
set -euo pipefail

need=()
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; then
  need+=(libvulkan1)
fi
# A Vulkan driver announces itself with an ICD manifest; without any, install lavapipe.
if ! ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json >/dev/null 2>&1; then
  need+=(mesa-vulkan-drivers)
fi
# The C++ compiler builds the FLIP image metric (nv-flip); pkg-config is used by some -sys crates.
command -v c++ >/dev/null 2>&1 || need+=(g++)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)

if ((${#need[@]})); then
  echo "pemlight: installing ${need[*]}" >&2
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
command -v cargo >/dev/null 2>&1 || {
  echo "pemlight: cargo not found; install Rust (https://rustup.rs) first" >&2
  exit 1
}

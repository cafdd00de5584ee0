#!/usr/bin/env bash
# Installs what pemlight needs on a fresh Debian 12 machine that already has Rust:
# the Vulkan loader, and Mesa's software Vulkan driver (lavapipe) when no Vulkan driver is
# present, so that everything runs without a GPU; a C++ compiler and pkg-config for the build;
# the X11 client libraries the viewer's window loads (libX11-xcb, libxkbcommon-x11) and Xvfb,
# the virtual X server its tests run on without a display; ffmpeg, which writes the MP4
# (H.264) videos of `pemlight render --out x.mp4` and the viewer's recordings (GIFs need no
# external tool, so a machine without ffmpeg loses only MP4).
#
# Idempotent: it installs only what is missing, and when nothing is missing it runs no apt
# command at all (no `apt-get update`). Before installing it prints the packages it was
# asked for, why, and apt's exact plan (every package apt will install, and any installed
# package apt would upgrade because a new one needs a newer version). Packages already
# installed are never upgraded (`apt-get install --no-upgrade`).
#
# The probes can be redirected, so that scripts/tests/install-deps.sh can test them:
#   PEMLIGHT_DEPS_DRY_RUN=1     print `would install: <packages>` (or `nothing`) on stdout
#                               and exit 0, without running apt or sudo
#   PEMLIGHT_DEPS_ICD_DIRS      colon-separated folders searched for Vulkan ICD manifests
#                               (*.json); default: the Vulkan loader's system folders
#   PEMLIGHT_DEPS_LDCONFIG      the `ldconfig` to ask for libvulkan.so.1
#   PEMLIGHT_DEPS_PATH          the PATH in which c++, pkg-config, Xvfb, ffmpeg and cargo are
#                               looked for
#   PEMLIGHT_DEPS_APT_GET       the apt-get to run (default apt-get)
#   PEMLIGHT_DEPS_SUDO          the command prefix for apt-get (default: sudo unless root;
#                               set it empty to run apt-get directly)
set -euo pipefail

say() { echo "pemlight: $*" >&2; }

dry_run="${PEMLIGHT_DEPS_DRY_RUN:-0}"
icd_dirs="${PEMLIGHT_DEPS_ICD_DIRS:-/usr/share/vulkan/icd.d:/etc/vulkan/icd.d:/usr/local/share/vulkan/icd.d:/usr/local/etc/vulkan/icd.d}"
probe_path="${PEMLIGHT_DEPS_PATH:-$PATH}"
apt_get="${PEMLIGHT_DEPS_APT_GET:-apt-get}"

have_command() { PATH="$probe_path" command -v "$1" >/dev/null 2>&1; }

# ldconfig lives in /sbin on Debian, which is not on an ordinary user's PATH.
ldconfig="${PEMLIGHT_DEPS_LDCONFIG:-}"
if [ -z "$ldconfig" ]; then
  for c in "$(command -v ldconfig 2>/dev/null || true)" /sbin/ldconfig /usr/sbin/ldconfig; do
    if [ -n "$c" ] && [ -x "$c" ]; then
      ldconfig="$c"
      break
    fi
  done
fi

need=()
why=()

# The Vulkan loader. The whole cache is read into a variable and matched in bash: piping
# `ldconfig -p` into `grep -q` fails at random under pipefail (grep exits at the first match,
# ldconfig dies of SIGPIPE, the pipeline's status is 141).
cache=""
if [ -n "$ldconfig" ]; then
  cache="$("$ldconfig" -p 2>/dev/null)" || cache=""
fi
if [[ "$cache" != *"libvulkan.so.1 "* ]]; then
  need+=(libvulkan1)
  if [ -n "$ldconfig" ]; then
    why+=("libvulkan1 (libvulkan.so.1 is not in the cache of $ldconfig)")
  else
    why+=("libvulkan1 (no ldconfig found to look for libvulkan.so.1)")
  fi
fi

# The X11 libraries the viewer (winit) loads at run time when it opens a window.
for lib in "libX11-xcb.so.1:libx11-xcb1" "libxkbcommon-x11.so.0:libxkbcommon-x11-0"; do
  so="${lib%%:*}"
  pkg="${lib#*:}"
  if [[ "$cache" != *"$so "* ]]; then
    need+=("$pkg")
    why+=("$pkg ($so is not in the ldconfig cache; the viewer's window loads it)")
  fi
done

# A Vulkan driver announces itself with an ICD manifest; without any, install lavapipe.
# Each folder is probed on its own, and a missing folder is no error.
found_icd=""
IFS=: read -r -a dirs <<<"$icd_dirs"
for d in "${dirs[@]}"; do
  [ -n "$d" ] && [ -d "$d" ] || continue
  for f in "$d"/*.json; do
    if [ -f "$f" ]; then
      found_icd="$f"
      break 2
    fi
  done
done
if [ -z "$found_icd" ]; then
  need+=(mesa-vulkan-drivers)
  why+=("mesa-vulkan-drivers (no Vulkan driver manifest *.json in ${icd_dirs//:/, })")
fi

# The C++ compiler builds the FLIP image metric (nv-flip); pkg-config is used by some -sys crates.
if ! have_command c++; then
  need+=(g++)
  why+=("g++ (no c++ on PATH)")
fi
if ! have_command pkg-config; then
  need+=(pkg-config)
  why+=("pkg-config (no pkg-config on PATH)")
fi
# The viewer's tests run in a window on a virtual X server when there is no display.
if ! have_command Xvfb; then
  need+=(xvfb)
  why+=("xvfb (no Xvfb on PATH; the viewer's tests need an X server)")
fi
# MP4 videos are encoded by ffmpeg (H.264); its tests skip without it.
if ! have_command ffmpeg; then
  need+=(ffmpeg)
  why+=("ffmpeg (no ffmpeg on PATH; MP4 videos are written through it)")
fi

if [ "$dry_run" = 1 ]; then
  if ((${#need[@]})); then
    for w in "${why[@]}"; do say "missing: $w"; done
    echo "would install: ${need[*]}"
  else
    echo "would install: nothing"
  fi
  have_command cargo || say "cargo not found; install Rust (https://rustup.rs) first"
  exit 0
fi

if ((${#need[@]})); then
  for w in "${why[@]}"; do say "missing: $w"; done
  if [ -n "${PEMLIGHT_DEPS_SUDO+set}" ]; then
    sudo="$PEMLIGHT_DEPS_SUDO"
  else
    sudo=""
    [ "$EUID" -eq 0 ] || sudo="sudo"
  fi
  export DEBIAN_FRONTEND=noninteractive
  say "running apt-get update, then installing ${need[*]} (no installed package is upgraded)"
  $sudo "$apt_get" update -qq
  # apt's exact plan: `Inst name (version …)` for a new package, `Inst name [old] (new …)` for
  # an upgrade, which apt makes only when a new package needs a newer installed dependency.
  plan="$("$apt_get" install -s --no-upgrade --no-install-recommends "${need[@]}")"
  new=()
  upgraded=()
  re_upgrade='^Inst ([^ ]+) \[([^]]+)\] \(([^ )]+)'
  re_new='^Inst ([^ ]+) \(([^ )]+)'
  while read -r line; do
    if [[ "$line" =~ $re_upgrade ]]; then
      upgraded+=("${BASH_REMATCH[1]} ${BASH_REMATCH[2]} -> ${BASH_REMATCH[3]}")
    elif [[ "$line" =~ $re_new ]]; then
      new+=("${BASH_REMATCH[1]} ${BASH_REMATCH[2]}")
    fi
  done <<<"$plan"
  if ((${#new[@]})); then
    say "apt will install ${#new[@]} package(s):"
    for p in "${new[@]}"; do say "  $p"; done
  else
    say "apt will install no new package"
  fi
  if ((${#upgraded[@]})); then
    say "apt will upgrade ${#upgraded[@]} installed package(s) that the new ones need newer:"
    for p in "${upgraded[@]}"; do say "  $p"; done
  fi
  $sudo "$apt_get" install -y -qq --no-upgrade --no-install-recommends "${need[@]}"
  say "done: ${#new[@]} package(s) installed, ${#upgraded[@]} upgraded"
else
  say "dependencies present (Vulkan loader, driver $found_icd, c++, pkg-config, X11 libraries, Xvfb, ffmpeg); installing nothing"
fi
have_command cargo || {
  say "cargo not found; install Rust (https://rustup.rs) first"
  exit 1
}

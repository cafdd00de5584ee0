#!/usr/bin/env bash
# Tests of scripts/install-deps.sh against fake folders and commands: the ICD manifest
# folders, ldconfig, the PATH probed for c++ / pkg-config / cargo, and apt-get are all
# redirected (see the variables at the top of install-deps.sh), so nothing here depends on
# the machine or installs anything. Prints `install-deps tests: N passed, M failed`; exits 1
# on any failure.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
script="$here/../install-deps.sh"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

passed=0
failed=0
ok() { passed=$((passed + 1)); echo "ok   $1"; }
bad() { failed=$((failed + 1)); echo "FAIL $1: $2"; }

# Fake commands. ldconfig-with prints a long cache (a few thousand lines after the loader's
# line, so that a `ldconfig -p | grep -q` pipeline would lose the race and die of SIGPIPE);
# ldconfig-without prints the same cache without libvulkan.so.1.
bin="$tmp/bin"
mkdir -p "$bin/tools"
for f in with without; do
  {
    echo '#!/usr/bin/env bash'
    echo 'echo "5000 libs found in cache \`/etc/ld.so.cache'"'"'"'
    echo 'printf "\tlibvulkan_lvp.so (libc6,x86-64) => /lib/x86_64-linux-gnu/libvulkan_lvp.so\n"'
    echo 'printf "\tlibX11-xcb.so.1 (libc6,x86-64) => /lib/x86_64-linux-gnu/libX11-xcb.so.1\n"'
    echo 'printf "\tlibxkbcommon-x11.so.0 (libc6,x86-64) => /lib/x86_64-linux-gnu/libxkbcommon-x11.so.0\n"'
    [ "$f" = with ] &&
      echo 'printf "\tlibvulkan.so.1 (libc6,x86-64) => /lib/x86_64-linux-gnu/libvulkan.so.1\n"'
    echo 'for i in $(seq 1 5000); do printf "\tlibz%d.so.1 (libc6,x86-64) => /lib/libz%d.so.1\n" $i $i; done'
  } >"$bin/ldconfig-$f"
  chmod +x "$bin/ldconfig-$f"
done
# The tools whose presence is probed on PEMLIGHT_DEPS_PATH.
for t in c++ pkg-config cargo Xvfb ffmpeg; do
  printf '#!/bin/sh\nexit 0\n' >"$bin/tools/$t"
  chmod +x "$bin/tools/$t"
done
# The same tools without Xvfb, and without ffmpeg.
mkdir -p "$bin/no-xvfb" "$bin/no-ffmpeg"
for t in c++ pkg-config cargo ffmpeg; do
  cp "$bin/tools/$t" "$bin/no-xvfb/$t"
done
for t in c++ pkg-config cargo Xvfb; do
  cp "$bin/tools/$t" "$bin/no-ffmpeg/$t"
done
# An ldconfig whose cache has the Vulkan loader but not the X11 libraries of the viewer.
{
  echo '#!/usr/bin/env bash'
  echo 'echo "3 libs found in cache"'
  echo 'printf "\tlibvulkan.so.1 (libc6,x86-64) => /lib/x86_64-linux-gnu/libvulkan.so.1\n"'
} >"$bin/ldconfig-no-x11"
chmod +x "$bin/ldconfig-no-x11"
# apt-get: logs each call to $FAKE_APT_LOG; `install -s` prints $FAKE_APT_PLAN.
cat >"$bin/apt-get" <<'EOS'
#!/usr/bin/env bash
echo "apt-get $*" >>"$FAKE_APT_LOG"
if [ "$1" = install ] && [ "$2" = -s ]; then cat "$FAKE_APT_PLAN"; fi
EOS
chmod +x "$bin/apt-get"

# ICD folders: usr (with a manifest), etc_empty (exists, no manifest), missing (absent).
mkdir -p "$tmp/usr/vulkan/icd.d" "$tmp/etc_empty/vulkan/icd.d" "$tmp/etc_full/vulkan/icd.d"
echo '{"ICD": {"library_path": "libvulkan_lvp.so"}}' >"$tmp/usr/vulkan/icd.d/lvp_icd.x86_64.json"
echo '{"ICD": {"library_path": "libvulkan_lvp.so"}}' >"$tmp/etc_full/vulkan/icd.d/lvp_icd.json"
echo 'not a manifest' >"$tmp/etc_empty/vulkan/icd.d/README"
usr="$tmp/usr/vulkan/icd.d"
etc_empty="$tmp/etc_empty/vulkan/icd.d"
etc_full="$tmp/etc_full/vulkan/icd.d"
missing1="$tmp/missing/usr/vulkan/icd.d"
missing2="$tmp/missing/etc/vulkan/icd.d"

# dry ICD_DIRS LDCONFIG PATH: the dry run's stdout; fails the test on a non-zero exit.
dry() {
  PEMLIGHT_DEPS_DRY_RUN=1 PEMLIGHT_DEPS_ICD_DIRS="$1" PEMLIGHT_DEPS_LDCONFIG="$2" \
    PEMLIGHT_DEPS_PATH="$3" bash "$script" 2>/dev/null
}

# expect NAME WANT ICD_DIRS LDCONFIG PATH
expect() {
  local name="$1" want="$2" got rc=0
  got="$(dry "$3" "$4" "$5")" || rc=$?
  if [ "$rc" -ne 0 ]; then
    bad "$name" "exit status $rc"
  elif [ "$got" != "would install: $want" ]; then
    bad "$name" "got '$got', want 'would install: $want'"
  else
    ok "$name"
  fi
}

with="$bin/ldconfig-with"
without="$bin/ldconfig-without"
tools="$bin/tools"

expect "both ICD folders missing -> mesa-vulkan-drivers" \
  mesa-vulkan-drivers "$missing1:$missing2" "$with" "$tools"
expect "only the /usr/share folder, with a manifest -> nothing" \
  nothing "$usr:$missing2" "$with" "$tools"
expect "ICD folders present but without a *.json -> mesa-vulkan-drivers" \
  mesa-vulkan-drivers "$missing1:$etc_empty" "$with" "$tools"
expect "manifest only in the /etc folder -> nothing" \
  nothing "$missing1:$etc_full" "$with" "$tools"
expect "loader absent -> libvulkan1" \
  libvulkan1 "$usr:$missing2" "$without" "$tools"
expect "no ldconfig at all -> libvulkan1 and the X11 libraries" \
  "libvulkan1 libx11-xcb1 libxkbcommon-x11-0" "$usr:$missing2" "$tmp/no-such-ldconfig" "$tools"
expect "no c++, no pkg-config, no Xvfb, no ffmpeg -> g++ pkg-config xvfb ffmpeg" \
  "g++ pkg-config xvfb ffmpeg" "$usr:$missing2" "$with" "$tmp/empty-path"
expect "no ffmpeg -> ffmpeg" \
  ffmpeg "$usr:$missing2" "$with" "$bin/no-ffmpeg"
expect "no Xvfb -> xvfb" \
  xvfb "$usr:$missing2" "$with" "$bin/no-xvfb"
expect "no X11 libraries of the viewer -> libx11-xcb1 libxkbcommon-x11-0" \
  "libx11-xcb1 libxkbcommon-x11-0" "$usr:$missing2" "$bin/ldconfig-no-x11" "$tools"
expect "nothing at all -> everything" \
  "libvulkan1 mesa-vulkan-drivers g++ pkg-config xvfb ffmpeg" "$missing1:$missing2" "$without" \
  "$tmp/empty-path"

# Repeated runs give the same answer: 20 runs each with the loader present and absent.
name="20 runs with a long ldconfig cache give the same answer (no SIGPIPE)"
answers=""
for i in $(seq 1 20); do
  a="$(dry "$usr:$missing2" "$with" "$tools")" || a="exit $?"
  b="$(dry "$usr:$missing2" "$without" "$tools")" || b="exit $?"
  answers+="$a|$b"$'\n'
done
distinct="$(printf %s "$answers" | sort -u)"
if [ "$distinct" = "would install: nothing|would install: libvulkan1" ]; then
  ok "$name"
else
  bad "$name" "answers: $(tr '\n' ';' <<<"$distinct")"
fi

# The real (non-dry) path with a fake apt-get.
run_real() {
  : >"$FAKE_APT_LOG"
  PEMLIGHT_DEPS_ICD_DIRS="$1" PEMLIGHT_DEPS_LDCONFIG="$with" PEMLIGHT_DEPS_PATH="$tools" \
    PEMLIGHT_DEPS_APT_GET="$bin/apt-get" PEMLIGHT_DEPS_SUDO="" bash "$script" 2>&1
}
export FAKE_APT_LOG="$tmp/apt.log" FAKE_APT_PLAN="$tmp/plan"
cat >"$FAKE_APT_PLAN" <<'EOS'
Reading package lists...
Inst libdrm-common [2.4.114-1] (2.4.114-1+deb12u1 Debian:12.9/stable [all])
Inst libvulkan-extra (1.0-1 Debian:12.9/stable [amd64])
Inst mesa-vulkan-drivers (22.3.6-1+deb12u2 Debian:12.9/stable [amd64])
Conf mesa-vulkan-drivers (22.3.6-1+deb12u2 Debian:12.9/stable [amd64])
EOS

name="nothing missing -> no apt-get call at all (no update)"
out="$(run_real "$usr:$missing2")" || out="exit $?: $out"
if [ ! -s "$FAKE_APT_LOG" ] && [[ "$out" == *"installing nothing"* ]]; then
  ok "$name"
else
  bad "$name" "apt calls: $(tr '\n' ';' <"$FAKE_APT_LOG") output: $out"
fi

name="missing driver -> plan announced (new and upgraded), then install --no-upgrade"
out="$(run_real "$missing1:$missing2")" || out="exit $?: $out"
want_log="apt-get update -qq
apt-get install -s --no-upgrade --no-install-recommends mesa-vulkan-drivers
apt-get install -y -qq --no-upgrade --no-install-recommends mesa-vulkan-drivers"
if [ "$(cat "$FAKE_APT_LOG")" != "$want_log" ]; then
  bad "$name" "apt calls: $(tr '\n' ';' <"$FAKE_APT_LOG")"
elif [[ "$out" != *"apt will install 2 package(s):"*"libvulkan-extra 1.0-1"*"mesa-vulkan-drivers 22.3.6-1+deb12u2"* ]] ||
  [[ "$out" != *"apt will upgrade 1 installed package(s)"*"libdrm-common 2.4.114-1 -> 2.4.114-1+deb12u1"* ]] ||
  [[ "$out" != *"done: 2 package(s) installed, 1 upgraded"* ]]; then
  bad "$name" "output: $out"
else
  ok "$name"
fi

echo "install-deps tests: $passed passed, $failed failed"
[ "$failed" -eq 0 ]

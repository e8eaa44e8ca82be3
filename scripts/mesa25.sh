#!/usr/bin/env bash
# Fetches Mesa 25.0.7's lavapipe from Debian 12's bookworm-backports into a cache folder,
# without installing it: the system's Mesa 22.3 stays as it is. Only the pinned version of
# the one package mesa-vulkan-drivers is downloaded (with a private apt source list, so the
# system's apt configuration is not touched) and unpacked; the driver runs on Debian 12's
# own LLVM 15 and libdrm. Prints the driver's ICD manifest, for VK_ICD_FILENAMES:
#   VK_ICD_FILENAMES=$(scripts/mesa25.sh) build/occflow devices
# Idempotent. docs/BENCH.md ("Mesa 25.0.7's lavapipe against 22.3") has what it measured.
# Usage: scripts/mesa25.sh   ($OCCFLOW_MESA25_DIR, default ~/.cache/occflow/mesa-25.0.7)
set -euo pipefail
version="25.0.7-2~bpo12+1"
dir="${OCCFLOW_MESA25_DIR:-${HOME:-/root}/.cache/occflow/mesa-25.0.7}"
lib="$dir/usr/lib/x86_64-linux-gnu/libvulkan_lvp.so"
icd="$dir/lvp_icd.json"
if [ -f "$icd" ] && [ -f "$lib" ]; then
  echo "$icd"
  exit 0
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/lists/partial" "$tmp/cache/archives/partial" "$tmp/deb"
echo "deb http://deb.debian.org/debian bookworm-backports main" >"$tmp/sources.list"
apt_opts=(-o Dir::Etc::sourcelist="$tmp/sources.list" -o Dir::Etc::sourceparts=-
  -o Dir::State::Lists="$tmp/lists" -o Dir::Cache="$tmp/cache" -o APT::Sandbox::User=root)
if ! apt-get "${apt_opts[@]}" update -qq >/dev/null 2>&1 ||
  ! (cd "$tmp/deb" && apt-get "${apt_opts[@]}" download "mesa-vulkan-drivers=$version" >/dev/null 2>&1); then
  echo "mesa25: could not download mesa-vulkan-drivers $version from bookworm-backports" >&2
  exit 1
fi
mkdir -p "$dir"
# Only lavapipe: the package's GPU drivers and layers are not unpacked.
dpkg-deb --fsys-tarfile "$tmp"/deb/mesa-vulkan-drivers_*.deb |
  tar -x -C "$dir" ./usr/lib/x86_64-linux-gnu/libvulkan_lvp.so ./usr/share/doc/mesa-vulkan-drivers/copyright
# The package's manifest names the library alone (found on the loader's search path, i.e.
# the system's 22.3); this one names the unpacked file.
cat >"$icd.tmp" <<EOF
{
    "ICD": {
        "api_version": "1.4.305",
        "library_path": "$lib"
    },
    "file_format_version": "1.0.0"
}
EOF
mv "$icd.tmp" "$icd"
echo "$icd"

#!/usr/bin/env bash
# Fetches the real photographs and footage that `occflow layered` cuts its layers from
# (and the videos used as unsupervised training pairs) out of Debian 12 packages, without
# installing them: each .deb is downloaded and only the listed files are unpacked into the
# user's cache. Nothing is committed; docs/PHOTOS.md lists every file, its package and its
# licence. Evaluation material (Middlebury's RubberWhale, the aloe and motorcycle stereo
# pairs, basketball) is never unpacked, and `occflow layered` refuses any photo whose
# SHA-256 is on its exclusion list (data/synth/photo_exclusions.cpp) all the same.
# Idempotent; prints the photo folder.
# Usage: scripts/fetch_photos.sh   ($OCCFLOW_PHOTO_DIR, default ~/.cache/occflow/photos)
set -euo pipefail
dir="${OCCFLOW_PHOTO_DIR:-${HOME:-/root}/.cache/occflow/photos}"

declare -A FILES
FILES[opencv-doc]="usr/share/doc/opencv-doc/examples/data:
  Blender_Suzanne1.jpg Blender_Suzanne2.jpg HappyFish.jpg aero1.jpg aero3.jpg apple.jpg
  baboon.jpg box_in_scene.png building.jpg butterfly.jpg chicky_512.png ela_original.jpg
  fruits.jpg graf1.png graf3.png home.jpg leuvenA.jpg leuvenB.jpg messi5.jpg orange.jpg
  smarties.png squirrel_cls.jpg starry_night.jpg stuff.jpg"
FILES[python3-skimage]="usr/lib/python3/dist-packages/skimage/data:
  astronaut.png brick.png camera.png chelsea.png coffee.png coins.png grass.png gravel.png
  hubble_deep_field.jpg ihc.png moon.png retina.jpg rocket.jpg"
FILES[mate-backgrounds]="usr/share/backgrounds/mate/nature:
  Aqua.jpg Blinds.jpg Dune.jpg FreshFlower.jpg Garden.jpg GreenMeadow.jpg LadyBird.jpg
  RainDrops.jpg Storm.jpg TwoWings.jpg Wood.jpg YellowFlower.jpg"
VIDEOS="usr/share/doc/opencv-doc/examples/data: tree.avi vtest.avi Megamind.avi"

complete() {
  for pkg in "${!FILES[@]}"; do
    for f in ${FILES[$pkg]#*:}; do [ -f "$dir/$pkg/$f" ] || return 1; done
  done
  for f in ${VIDEOS#*:}; do [ -f "$dir/videos/$f" ] || return 1; done
}
if complete; then
  echo "$dir"
  exit 0
fi

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
download() {
  (cd "$tmp" && apt-get download "$1" >/dev/null 2>&1) && return 0
  # The package lists may be missing on a fresh machine.
  if [ "$(id -u)" -eq 0 ]; then apt-get update -qq >/dev/null 2>&1 || true; fi
  (cd "$tmp" && apt-get download "$1" >/dev/null 2>&1) || {
    echo "fetch_photos: could not download $1 (apt-get download)" >&2
    exit 1
  }
}
# Unpacks the named files of a package into $2 (flat), and its copyright file beside them.
unpack() {
  local pkg="$1" out="$2" spec="$3" sub names=()
  sub="${spec%%:*}"
  for f in ${spec#*:}; do names+=("./$sub/$f"); done
  names+=("./usr/share/doc/$pkg/copyright")
  mkdir -p "$tmp/x-$pkg" "$out"
  dpkg-deb --fsys-tarfile "$tmp/$pkg"_*.deb | tar -x -C "$tmp/x-$pkg" "${names[@]}"
  for f in ${spec#*:}; do cp "$tmp/x-$pkg/$sub/$f" "$out/$f.part" && mv "$out/$f.part" "$out/$f"; done
  cp "$tmp/x-$pkg/usr/share/doc/$pkg/copyright" "$out/COPYRIGHT"
}
for pkg in "${!FILES[@]}"; do
  download "$pkg"
  unpack "$pkg" "$dir/$pkg" "${FILES[$pkg]}"
done
unpack opencv-doc "$dir/videos" "$VIDEOS"
echo "$dir"

#!/bin/sh
# Makes an arm64 Debian root holding the C++ core's build dependencies (OpenCV, Eigen,
# GoogleTest), for a cross build against it (as sysroot) and for running its programs under
# qemu-aarch64-static -L ROOT. Usage: make_root.sh ROOT [SUITE] [MIRROR]
#
# debootstrap --foreign downloads the packages and unpacks the base on the host; the second stage
# then configures them inside the root, under qemu through binfmt_misc. Where binfmt_misc cannot
# be registered (an unprivileged container), or with AGV_ARM64_NO_BINFMT=1, the packages are only
# unpacked, and the two links their install scripts would have made are made here instead:
# enough for a sysroot and for qemu -L, which is all the root is used for.
set -eu

root=${1:?usage: make_root.sh ROOT [SUITE] [MIRROR]}
suite=${2:-bookworm}
mirror=${3:-http://deb.debian.org/debian}
packages=libopencv-dev,libeigen3-dev,libgtest-dev,libstdc++-12-dev,libc6-dev
complete="$root/.agv-root-complete"

if [ -e "$complete" ]; then
  echo "arm64 root: $root is complete"
  exit 0
fi

# True when the kernel runs aarch64 programs through qemu (registering it if we may).
binfmt_ready() {
  [ "${AGV_ARM64_NO_BINFMT:-0}" = 1 ] && return 1
  if [ ! -e /proc/sys/fs/binfmt_misc/register ]; then
    mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc 2>/dev/null || return 1
  fi
  if [ ! -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ]; then
    update-binfmts --enable qemu-aarch64 >/dev/null 2>&1 || return 1
  fi
  grep -q '^enabled' /proc/sys/fs/binfmt_misc/qemu-aarch64 2>/dev/null
}

# Every downloaded package unpacked over the root, keeping its merged /usr links (lib -> usr/lib).
unpack_all() {
  for deb in "$1"/var/cache/apt/archives/*.deb; do
    dpkg-deb --fsys-tarfile "$deb" | tar -x --keep-directory-symlink -C "$1"
  done
}

# The links the alternatives system makes for the BLAS and LAPACK that OpenCV loads.
link_alternatives() {
  lib="$1/usr/lib/aarch64-linux-gnu"
  for pair in blas/libblas.so.3 lapack/liblapack.so.3; do
    if [ -e "$lib/$pair" ] && [ ! -e "$lib/${pair#*/}" ]; then
      ln -s "$pair" "$lib/${pair#*/}"
    fi
  done
}

# Absolute links (libz.so -> /lib/..., libblas.so.3 -> /etc/alternatives/...) would point into
# the host from a sysroot: made relative.
relative_links() {
  find "$1/usr/lib" "$1/etc" -type l -lname '/*' | while read -r link; do
    target=$(readlink "$link")
    ln -sfn "$(realpath -m -s --relative-to="$(dirname "$link")" "$1$target")" "$link"
  done
}

if [ ! -e "$root/debootstrap/debootstrap" ]; then  # no first stage, or an interrupted one
  echo "arm64 root: debootstrap first stage ($suite from $mirror) into $root"
  if [ -d "$root" ] && mount | grep -q " on $(realpath "$root")/"; then
    echo "arm64 root: something is mounted inside $root; not removing it" >&2
    exit 1
  fi
  rm -rf "$root"
  mkdir -p "$root"
  debootstrap --arch arm64 --foreign --variant=minbase --include="$packages" \
    "$suite" "$root" "$mirror"
fi

if binfmt_ready; then
  echo "arm64 root: second stage under qemu (binfmt_misc)"
  cp /usr/bin/qemu-aarch64-static "$root/usr/bin/"
  chroot "$root" /debootstrap/debootstrap --second-stage
else
  echo "arm64 root: no binfmt_misc; unpacking the packages without configuring them"
  unpack_all "$root"
  link_alternatives "$root"
  rm -rf "$root/debootstrap"
fi
relative_links "$root"
rm -f "$root"/var/cache/apt/archives/*.deb
touch "$complete"
echo "arm64 root: $root is complete"

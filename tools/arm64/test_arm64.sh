#!/bin/sh
# The C++ core on aarch64: cross-builds the core, its GoogleTest tests and the examples against
# an arm64 Debian root, runs them all under qemu-aarch64-static, and compares the line pipeline's
# digest (tests/cpp/test_line_digest.cpp) with the x86-64 build's byte for byte.
# Usage: test_arm64.sh HOST_TEST_BINARY   (the x86-64 agv_core_tests of the same sources)
set -eu

host_tests=${1:?usage: test_arm64.sh HOST_TEST_BINARY}
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
out="$src/build/arm64"
root="$out/root"
build="$out/ctest"
jobs=${JOBS:-2}
apt_packages="qemu-user-static debootstrap binfmt-support g++-aarch64-linux-gnu"
start=$(date +%s)

step() { echo "test-arm64: $1 ($(($(date +%s) - start)) s)"; }

if ! dpkg -s $apt_packages >/dev/null 2>&1; then
  step "apt: installing $apt_packages"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $apt_packages
fi

mirror=$(sed -n 's/^URIs: *\(http[^ ]*debian\)$/\1/p' /etc/apt/sources.list.d/debian.sources \
  2>/dev/null | head -n 1)
"$here/make_root.sh" "$root" bookworm "${mirror:-http://deb.debian.org/debian}"
step "root ready"

cmake -S "$src" -B "$build" -DCMAKE_TOOLCHAIN_FILE="$here/aarch64-linux-gnu.cmake" \
  -DAGV_ARM64_ROOT="$root" -DCMAKE_BUILD_TYPE=Release -DAGV_BUILD_TESTS=ON \
  -DAGV_BUILD_PYTHON=OFF >/dev/null
cmake --build "$build" -j"$jobs"
step "cross build done"

# Every test and example, each run by qemu-aarch64-static -L ROOT (the toolchain's emulator).
ctest --test-dir "$build" --output-on-failure -j"$jobs"
step "ctest under qemu done"
echo "test-arm64: LineDispatch passed under qemu: the aarch64 build holds no AVX2 code and" \
  "runs the portable path"

AGV_LINE_DIGEST_FILE="$out/digest-x86_64.txt" "$host_tests" --gtest_filter='LineDigest.*' \
  --gtest_brief=1 >/dev/null
AGV_LINE_DIGEST_FILE="$out/digest-aarch64.txt" qemu-aarch64-static -L "$root" \
  "$build/agv_core_tests" --gtest_filter='LineDigest.*' --gtest_brief=1 >/dev/null
if ! cmp -s "$out/digest-x86_64.txt" "$out/digest-aarch64.txt"; then
  echo "test-arm64: the line pipeline's outputs differ between x86-64 and aarch64:" >&2
  diff "$out/digest-x86_64.txt" "$out/digest-aarch64.txt" | head -n 20 >&2
  exit 1
fi
echo "test-arm64: line pipeline digest bit-identical on x86-64 and aarch64:" \
  "$(wc -l <"$out/digest-aarch64.txt") lines, sha256" \
  "$(sha256sum "$out/digest-aarch64.txt" | cut -c1-16)"
step "passed"

#!/usr/bin/env bash
# Prepares, on a CPU machine with cargo, the bundle that benches/gpu_check.sh runs on a GPU
# machine that has no network and no Rust toolchain:
#
#   benches/gpu_bundle.sh [DEST]          (default target/gpu-bundle; also DEST.tar.gz)
#
# The bundle: the release binary, stripped (~10 MB; the line tables alone would be ~57 MB), the
# check script, GLIBC_REQUIRED (the newest glibc symbol version the binary needs, for the
# preflight), BUILD (commit, date, rustc) and, when this machine has one, the Vulkan loader
# libvulkan.so.1 (the check puts it on LD_LIBRARY_PATH when the GPU machine has none). The
# check's scenarios are the binary's built-in defaults with `--set` overrides: no file to carry.
# Prints the bundle's size, which must stay well below a 64 MiB transfer.
set -euo pipefail
cd "$(dirname "$0")/.."
DEST="${1:-target/gpu-bundle}"
cargo build --release --quiet
rm -rf "$DEST"
mkdir -p "$DEST"
strip -o "$DEST/railfault" target/release/railfault
cp benches/gpu_check.sh "$DEST/gpu_check.sh"
grep -ao 'GLIBC_2\.[0-9]*' "$DEST/railfault" | sort -uV | tail -1 | sed 's/GLIBC_//' > "$DEST/GLIBC_REQUIRED"
{
  echo "commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git diff --quiet 2>/dev/null || echo ' (dirty)')"
  echo "built: $(date -u +%Y-%m-%dT%H:%MZ) on $(uname -m), $(rustc --version 2>/dev/null || echo 'rustc unknown')"
} > "$DEST/BUILD"
loader="$(ldconfig -p 2>/dev/null | awk '/libvulkan\.so\.1 .*x86-64|libvulkan\.so\.1 .*=>/ { print $NF; exit }')"
if [ -n "$loader" ] && [ -e "$loader" ]; then
  cp -L "$loader" "$DEST/libvulkan.so.1"
else
  echo "note: no libvulkan.so.1 on this machine; the bundle relies on the GPU machine's loader" >&2
fi
tar -C "$(dirname "$DEST")" -czf "$DEST.tar.gz" "$(basename "$DEST")"
bytes=$(stat -c %s "$DEST.tar.gz")
echo "bundle: $DEST ($(du -sh "$DEST" | cut -f1) unpacked), $DEST.tar.gz $((bytes / 1024 / 1024)) MiB ($bytes bytes); glibc >= $(cat "$DEST/GLIBC_REQUIRED")"
if [ "$bytes" -ge $((48 * 1024 * 1024)) ]; then
  echo "error: the bundle is over 48 MiB, too close to a 64 MiB transfer" >&2
  exit 1
fi
echo "on the GPU machine: tar xzf $(basename "$DEST").tar.gz && $(basename "$DEST")/gpu_check.sh   (report in ./gpu_check_out)"

#!/usr/bin/env bash
# Checks the systemd units with `systemd-analyze verify`.
#
# usage: deploy/verify-units.sh [BIN_DIR]
#
# The units name /usr/local/bin/pipetrack-<stage> (where install.sh puts the
# binaries); verify wants ExecStart to exist, so a copy of the units pointing
# at BIN_DIR (default target/debug) is verified. Any warning fails the check.
set -euo pipefail
cd "$(dirname "$0")/.."
bin_dir="$(realpath "${1:-target/debug}")"
for s in capture vision tracker motion; do
    [ -x "$bin_dir/pipetrack-$s" ] || { echo "missing $bin_dir/pipetrack-$s (cargo build first)" >&2; exit 1; }
done
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for f in deploy/systemd/*.service deploy/systemd/*.target; do
    sed "s#/usr/local/bin/#$bin_dir/#g" "$f" > "$tmp/$(basename "$f")"
done
out="$(cd "$tmp" && SYSTEMD_LOG_LEVEL=notice systemd-analyze verify --man=no ./*.target ./*.service 2>&1)" || { echo "$out"; exit 1; }
# verify exits 0 on some warnings; only messages about our units count.
if echo "$out" | grep -E "pipetrack" >/dev/null; then
    echo "$out"
    exit 1
fi
echo "systemd-analyze verify: $(ls "$tmp" | wc -l) units OK"

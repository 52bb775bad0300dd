#!/usr/bin/env bash
# Installs pipetrack on a robot (Debian/Ubuntu with systemd), as root:
#   deploy/install.sh [--no-build] [--no-start]
#
# - builds the release binaries (with the V4L2 camera: `--features camera`,
#   which needs libclang: apt-get install libclang-dev) unless --no-build;
# - creates the system user `pipetrack` (groups video and dialout: camera and
#   serial port), the only user every stage runs as;
# - installs the binaries to /usr/local/bin, the configuration to
#   /etc/pipetrack/pipetrack.toml (from deploy/robot.toml, kept if present),
#   the iceoryx2 configuration to /etc/pipetrack/iceoryx2.toml and
#   /etc/iceoryx2/iceoryx2.toml, the tmpfiles rule for /run/pipetrack, and the
#   units to /etc/systemd/system;
# - enables pipetrack.target and (unless --no-start) starts it.
set -euo pipefail
cd "$(dirname "$0")/.."
build=1
start=1
for a in "$@"; do
    case "$a" in
        --no-build) build=0 ;;
        --no-start) start=0 ;;
        *) echo "usage: $0 [--no-build] [--no-start]" >&2; exit 2 ;;
    esac
done
[ "$(id -u)" -eq 0 ] || { echo "run as root" >&2; exit 1; }

if [ "$build" -eq 1 ]; then
    cargo build --release --features camera -p pipetrack-capture
    cargo build --release -p pipetrack-vision -p pipetrack-tracker -p pipetrack-motion -p pipetrack-supervisor -p pipetrack-cli
fi

if ! id pipetrack >/dev/null 2>&1; then
    useradd --system --no-create-home --home-dir /nonexistent --shell /usr/sbin/nologin pipetrack
fi
usermod -a -G video,dialout pipetrack

for b in pipetrack-capture pipetrack-vision pipetrack-tracker pipetrack-motion pipetrack-supervisor pipetrack; do
    [ -x "target/release/$b" ] && install -m 0755 "target/release/$b" /usr/local/bin/
done

install -d -m 0755 /etc/pipetrack /etc/iceoryx2 /usr/local/share/doc/pipetrack
[ -e /etc/pipetrack/pipetrack.toml ] || install -m 0644 deploy/robot.toml /etc/pipetrack/pipetrack.toml
install -m 0644 deploy/iceoryx2.toml /etc/pipetrack/iceoryx2.toml
install -m 0644 deploy/iceoryx2.toml /etc/iceoryx2/iceoryx2.toml
install -m 0644 deploy/README.md /usr/local/share/doc/pipetrack/README.md
install -m 0644 deploy/tmpfiles.conf /etc/tmpfiles.d/pipetrack.conf
systemd-tmpfiles --create /etc/tmpfiles.d/pipetrack.conf

for u in deploy/systemd/*.service deploy/systemd/*.target; do
    install -m 0644 "$u" /etc/systemd/system/
done
systemctl daemon-reload
# Every stage checks the installed configuration before anything starts.
for s in capture vision tracker motion; do
    runuser -u pipetrack -- /usr/local/bin/pipetrack-$s --config /etc/pipetrack/pipetrack.toml --check
done
systemctl enable pipetrack.target pipetrack-capture.service pipetrack-vision.service \
    pipetrack-tracker.service pipetrack-motion.service
if [ "$start" -eq 1 ]; then
    systemctl restart pipetrack.target
    systemctl --no-pager status 'pipetrack-*' || true
fi
echo "installed; see: pipetrack status --config /etc/pipetrack/pipetrack.toml"

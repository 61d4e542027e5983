#!/usr/bin/env bash
# test-package.sh — build the Debian package, install it on this machine, and run the service
# from the installed files against the installed simulator, as systemd would start them:
#   deploy/test-package.sh [BUILD_DIR]        (default build/; needs root or sudo)
# Checks: apt resolves the package's dependencies; systemd-analyze verify passes on both units;
# the brrdf user exists in dialout and plugdev; brrdfd, started with the unit's ExecStart as its
# User= and a NOTIFY_SOCKET, says READY=1; brrdfctl sees every device; the installed Python
# client captures through the installed daemon into /var/lib/brrdf; SIGTERM gives STOPPING=1
# and exit 0. (systemd itself is not PID 1 in CI: the units' sandboxing is checked statically.)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
die() { echo "test-package: FAILED: $*" >&2; exit 1; }

echo "== package ($build)"
cmake --build "$build" --target package
deb=$(ls -t "$build"/brrdf_*_amd64.deb | head -n 1)
echo "== install $deb"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get install -y -qq --no-install-recommends "./$deb"
dpkg -s brrdf | grep -q "^Status: install ok installed" || die "dpkg does not list brrdf as installed"

echo "== installed files"
for f in /usr/sbin/brrdfd /usr/bin/brrdfctl /usr/bin/brrdf-sim /usr/bin/brrdf-hal-probe /usr/bin/brrdf-capture \
         /etc/brrdf/brrdfd.toml /etc/brrdf/rig.toml /usr/share/brrdf/materials/spectralon.toml \
         /usr/lib/systemd/system/brrdfd.service /usr/lib/udev/rules.d/60-brrdf.rules \
         /usr/share/bash-completion/completions/brrdfctl /usr/share/man/man8/brrdfd.8.gz /usr/share/doc/brrdf/deploy.md; do
  [ -e "$f" ] || die "$f is not installed"
done
/usr/sbin/brrdfd --version | grep -q "^brrdfd " || die "brrdfd --version"
/usr/bin/brrdf-sim --list-materials | grep -qx spectralon || die "brrdf-sim does not find the installed materials"
id -nG brrdf | tr ' ' '\n' | grep -qx dialout || die "user brrdf is not in dialout"
id -nG brrdf | tr ' ' '\n' | grep -qx plugdev || die "user brrdf is not in plugdev"
[ "$(stat -c %U /var/lib/brrdf/sessions)" = brrdf ] || die "/var/lib/brrdf/sessions is not brrdf's"

echo "== systemd-analyze verify"
man_check=--man=yes
command -v man >/dev/null 2>&1 || man_check=--man=no
systemd-analyze verify "$man_check" /usr/lib/systemd/system/brrdfd.service /usr/lib/systemd/system/brrdf-sim.service
systemd-analyze security --offline=yes --threshold=30 /usr/lib/systemd/system/brrdfd.service | tail -n 1

exec_start() { sed -n 's/^ExecStart=//p' "$1"; }
work=$(mktemp -d)
chmod 755 "$work"
sim_pid="" daemon_pid="" listener_pid=""
cleanup() {
  [ -z "$daemon_pid" ] || kill "$daemon_pid" 2>/dev/null || true
  [ -z "$sim_pid" ] || kill "$sim_pid" 2>/dev/null || true
  [ -z "$listener_pid" ] || kill "$listener_pid" 2>/dev/null || true
  wait 2>/dev/null || true
  $SUDO rm -rf "$work"
}
trap cleanup EXIT

echo "== brrdf-sim as brrdf-sim.service starts it: $(exec_start /usr/lib/systemd/system/brrdf-sim.service) --time-scale 50"
# shellcheck disable=SC2046
$SUDO setpriv --reuid=nobody --regid=nogroup --clear-groups $(exec_start /usr/lib/systemd/system/brrdf-sim.service) \
  --time-scale 50 >"$work/sim.log" 2>&1 &
sim_pid=$!
for _ in $(seq 1 100); do grep -q "ready\|serving\|camera" "$work/sim.log" 2>/dev/null && break; sleep 0.2; done

# systemd's side of sd_notify: a datagram socket the service's user may write to.
/usr/bin/python3 - "$work/notify.sock" "$work/notify.log" <<'PY' &
import os, socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1])
os.chmod(sys.argv[1], 0o666)
with open(sys.argv[2], "a", buffering=1) as log:
    while True:
        log.write(s.recv(4096).decode() + "\n---\n")
PY
listener_pid=$!
for _ in $(seq 1 50); do [ -S "$work/notify.sock" ] && break; sleep 0.1; done

echo "== brrdfd as brrdfd.service starts it: $(exec_start /usr/lib/systemd/system/brrdfd.service)"
# shellcheck disable=SC2046
$SUDO env NOTIFY_SOCKET="$work/notify.sock" setpriv --reuid=brrdf --regid=brrdf --init-groups \
  $(exec_start /usr/lib/systemd/system/brrdfd.service) >"$work/brrdfd.log" 2>&1 &
daemon_pid=$!
for _ in $(seq 1 300); do grep -q "READY=1" "$work/notify.log" 2>/dev/null && break; sleep 0.2; done
grep -q "READY=1" "$work/notify.log" || { cat "$work/brrdfd.log"; die "brrdfd never said READY=1"; }
echo "test-package: brrdfd said: $(grep -A1 READY=1 "$work/notify.log" | tr '\n' ' ')"

socket=unix:/var/lib/brrdf/sessions/brrdfd.sock
connected() {  # how many devices brrdfd reports connected
  /usr/bin/brrdfctl --server "$socket" --json status 2>/dev/null |
    /usr/bin/python3 -c 'import json, sys; print(sum(1 for d in json.load(sys.stdin).get("devices", []) if d.get("connected")))' 2>/dev/null ||
    echo 0
}
for _ in $(seq 1 60); do [ "$(connected)" -ge 5 ] && break; sleep 0.5; done
/usr/bin/brrdfctl --server "$socket" status || true
[ "$(connected)" -ge 5 ] || { cat "$work/brrdfd.log"; die "brrdfd does not see all five devices"; }

echo "== a capture through the installed Python client"
/usr/bin/brrdf-capture --address "$socket" --angles 30,60 --grid 400:720:160 --exposures-us 1000,20000 \
  --uncalibrated --timeout-s 300 || { tail -n 30 "$work/brrdfd.log"; die "brrdf-capture failed"; }
file=$(ls -t /var/lib/brrdf/sessions/*.h5 | head -n 1)
[ "$(stat -c %U "$file")" = brrdf ] || die "$file is not brrdf's"
h5ls "$file/frames" >/dev/null || die "$file does not read"

echo "== a report with the installed figure script"
/usr/bin/brrdfctl report "$file" -o "$work/report" --truth spectralon >/dev/null || die "brrdfctl report failed"
for f in accuracy.pdf accuracy.svg matrix-1.png renderings.png index.html; do
  [ -s "$work/report/$f" ] || die "the report has no $f (share/brrdf/report_figures.py under /usr/bin/python3)"
done

echo "== SIGTERM"
$SUDO kill -TERM "$daemon_pid"
rc=0
wait "$daemon_pid" || rc=$?
daemon_pid=""
[ "$rc" = 0 ] || die "brrdfd exited $rc on SIGTERM"
grep -q "STOPPING=1" "$work/notify.log" || die "brrdfd never said STOPPING=1"
grep -qE '^[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:.]+Z info ' "$work/brrdfd.log" || die "brrdfd's log stamps are not UTC with Z"
echo "test-package: OK ($deb: installed, verified, served, captured into $file, stopped)"

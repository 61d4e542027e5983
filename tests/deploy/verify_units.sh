#!/usr/bin/env bash
# verify_units.sh SYSTEMD_ANALYZE UNIT_DIR BRRDFD BRRDF_SIM — systemd-analyze verify of the
# units with ExecStart pointed at the build tree's binaries (it checks they exist) and without
# the man-page check (the pages are installed by the package; deploy/test-package.sh verifies
# the installed units with it).
set -euo pipefail
analyze=$1 units=$2 brrdfd=$3 sim=$4
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed "s|/usr/sbin/brrdfd|$brrdfd|" "$units/brrdfd.service" >"$work/brrdfd.service"
sed "s|/usr/bin/brrdf-sim|$sim|" "$units/brrdf-sim.service" >"$work/brrdf-sim.service"
grep -q "^ExecStart=$brrdfd " "$work/brrdfd.service"
grep -q "^ExecStart=$sim " "$work/brrdf-sim.service"
out=$("$analyze" verify --man=no "$work/brrdfd.service" "$work/brrdf-sim.service" 2>&1) || { echo "$out"; exit 1; }
# verify exits 0 on some warnings (unknown keys): none allowed.
[ -z "$out" ] || { echo "$out"; exit 1; }
grep -q "^Type=notify$" "$work/brrdfd.service"
grep -q "^WatchdogSec=" "$work/brrdfd.service"
echo "both units verify"

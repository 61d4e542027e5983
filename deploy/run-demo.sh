#!/usr/bin/env bash
# run-demo.sh — the README's first command: install, build, start brrdf-sim and brrdfd on this
# machine, calibrate on the simulated Spectralon, then run a (calibrated) PCA-steered capture end
# to end with brrdfctl over gRPC, fetch the session file and write a report folder
# (out/demo/report/index.html). Everything stays on 127.0.0.1.
set -euo pipefail
cd "$(dirname "$0")/.."

./deploy/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j "$(nproc)" --target brrdf-sim brrdfd brrdfctl

out=out/demo
mkdir -p "$out"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

# The virtual rig on its default ports (deploy/rig/sim.toml names them), 100× faster than real
# time while a device is busy: the capture's ~20 min of rig time take seconds. MATERIAL is what
# the simulated turntable carries (brrdf-sim shows one per process).
start_rig() {  # material, log suffix
  ./build/simulator/brrdf-sim --material "$1" --time-scale 100 --no-pty >"$out/brrdf-sim$2.log" 2>&1 &
  local sim=$!
  pids+=($sim)
  # Every server of the rig up before the daemon opens it (its last startup line names the
  # control socket): on a loaded machine the material's set-up takes seconds, and a daemon that
  # finds no device only re-opens them when a session starts.
  for _ in $(seq 600); do   # ≤ 60 s
    kill -0 "$sim" 2>/dev/null || { cat "$out/brrdf-sim$2.log"; echo "run-demo: brrdf-sim exited at start" >&2; exit 1; }
    grep -q "^control (status, faults)" "$out/brrdf-sim$2.log" && break
    sleep 0.1
  done
  grep -q "^control (status, faults)" "$out/brrdf-sim$2.log" || { cat "$out/brrdf-sim$2.log"; echo "run-demo: brrdf-sim did not come up within 60 s" >&2; exit 1; }
  ./build/daemon/brrdfd --config deploy/brrdfd-sim.toml >"$out/brrdfd$2.log" 2>&1 &
  pids+=($!)
  for _ in $(seq 100); do grep -q "listening on" "$out/brrdfd$2.log" && break; sleep 0.1; done
  grep "listening on" "$out/brrdfd$2.log" || { cat "$out/brrdfd$2.log"; exit 1; }
}

# brrdfctl, as a scientist at a desk would use it. First the calibration a lab runs before its
# samples (docs/calibration.md): the Spectralon on the turntable, every pair of the plan's grid at
# three angles; brrdfd keeps the calibration file and calibrates every later session with it.
ctl=./build/client/brrdfctl
export BRRDF_SERVER=127.0.0.1:50151
plan_flags=(--first 20 --last 100 --step 20 --grid 400:720:80 --exposures-us 2000,30000,400000,4000000)
start_rig spectralon -calibration
"$ctl" capture --sample spectralon --name "demo: Spectralon calibration" --plan calibration \
  --first 20 --last 100 --step 40 --grid 400:720:80 --exposures-us 2000,30000,400000,4000000 --follow |
  tee "$out/calibration.txt"
cleanup
pids=()

# Then the sample: the rig's status, a PCA-steered plan estimated before anything runs, the
# capture followed live, the session file fetched (resumable, SHA-256 checked), and a report
# folder to open in a browser.
start_rig fluorescent-yellow ""
"$ctl" status | tee "$out/status.txt"
"$ctl" plan full "${plan_flags[@]}" --estimate | tee "$out/plan-full.txt"
"$ctl" plan pca "${plan_flags[@]}" --basis 20,60,100 --pairs-per-angle 4 --estimate -o "$out/plan-pca.json" |
  tee "$out/plan-pca.txt"
"$ctl" capture --sample fluorescent-yellow --name "demo: fluorescent yellow, PCA-steered" \
  --plan "$out/plan-pca.json" --follow | tee "$out/capture.txt"
id=$("$ctl" sessions --json | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["sessions"][0]["id"])')
"$ctl" show "$id" | tee "$out/show.txt"
"$ctl" fetch "$id" -o "$out/session.h5"
"$ctl" report "$out/session.h5" -o "$out/report" | tee "$out/report.txt"
echo "report: $out/report/index.html (open it in a browser); session file: $out/session.h5 (docs/file-format.md)"

# The paper's plan through the product, every strategy once (docs/campaign.md): the quick
# variant here — FULL's rig time against OURS', measured, and the accuracy of each.
cleanup
pids=()
./deploy/run-campaign.sh --quick --material fluorescent-orange --out "$out/campaign" | tee "$out/campaign.txt" | tail -n 6

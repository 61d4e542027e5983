#!/usr/bin/env bash
# run-demo.sh — the README's first command: install, build, start brrdf-sim and brrdfd on this
# machine, and run a real capture end to end through the gRPC API (a Python client generated
# from proto/), then read the session file with h5py. Everything stays on 127.0.0.1.
set -euo pipefail
cd "$(dirname "$0")/.."

./deploy/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j "$(nproc)" --target brrdf-sim brrdfd brrdf_python_stubs

out=out/demo
mkdir -p "$out"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

# The virtual rig on its default ports (deploy/rig/sim.toml names them), 100× faster than real
# time while a device is busy: the capture's ~20 min of rig time take seconds.
./build/simulator/brrdf-sim --material fluorescent-yellow --time-scale 100 --no-pty >"$out/brrdf-sim.log" 2>&1 &
pids+=($!)
sleep 1
./build/daemon/brrdfd --config deploy/brrdfd-sim.toml >"$out/brrdfd.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do grep -q "listening on" "$out/brrdfd.log" && break; sleep 0.1; done
grep "listening on" "$out/brrdfd.log" || { cat "$out/brrdfd.log"; exit 1; }

# A FULL plan: 3 turntable angles × 15 wavelength pairs (λ 400…720 nm in 80 nm steps) × a
# 4-exposure bracket, dark frames first; followed live, the file read while it is written.
/usr/bin/python3 client/python/brrdf_capture.py --stubs build/proto/python --address 127.0.0.1:50151 \
  --name "demo: fluorescent yellow" --material fluorescent-yellow --angles 20,60,100 \
  --grid 400:720:80 --exposures-us 2000,30000,400000,4000000 --reflection-check | tee "$out/capture.txt"
echo "session files: build/sessions/ (docs/file-format.md); logs: $out/"

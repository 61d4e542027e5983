#!/usr/bin/env bash
# run-demo.sh — the README's first command: install, build, and run the main job.
# Until the daemon and simulator land this is the core demo: a synthetic fluorescent sphere
# measured through the whole core pipeline, with pictures written to out/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."

./deploy/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j "$(nproc)" --target brrdf-demo
./build/tools/demo/brrdf-demo --out out/demo

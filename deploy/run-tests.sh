#!/usr/bin/env bash
# run-tests.sh — the README's second command: install every dependency, build, run all tests,
# build the Debian package, install it and run the service from it against the simulator, then
# build again under AddressSanitizer + UndefinedBehaviorSanitizer and run the tests once more.
set -euo pipefail
cd "$(dirname "$0")/.."

./deploy/install-deps.sh
jobs=$(nproc)

echo "== release build + tests (build/)"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j "$jobs"
ctest --test-dir build --output-on-failure -j "$jobs"

echo "== Debian package: build, install, run the service from the installed files (deploy/test-package.sh)"
./deploy/test-package.sh build

echo "== ASan + UBSan build + tests (build-sanitize/)"
cmake -S . -B build-sanitize -G Ninja -DCMAKE_BUILD_TYPE=Debug -DBRRDF_SANITIZE=ON \
  -DBRRDF_BUILD_BENCH=OFF
cmake --build build-sanitize -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-sanitize --output-on-failure -j "$jobs"

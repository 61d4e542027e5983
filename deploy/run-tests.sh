#!/usr/bin/env bash
# run-tests.sh — the README's second command: install every dependency, build, run all tests,
# build the Debian package, install it and run the service from it against the simulator, then
# build again under AddressSanitizer + UndefinedBehaviorSanitizer and run the tests once more,
# then run every fuzz target (libFuzzer, clang, ASan + UBSan) for a bounded time from its seeds.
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

echo "== libFuzzer targets: clang, ASan + UBSan, each ${BRRDF_FUZZ_SECONDS:-20} s from its seed corpus (build-fuzz/)"
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_C_COMPILER=clang-14 -DBRRDF_FUZZ=ON -DBRRDF_BUILD_BENCH=OFF -DBRRDF_FUZZ_SECONDS="${BRRDF_FUZZ_SECONDS:-20}"
cmake --build build-fuzz -j "$jobs" --target brrdf_fuzz_targets
ctest --test-dir build-fuzz --output-on-failure -j "$jobs"

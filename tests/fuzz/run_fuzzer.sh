#!/bin/sh
# run_fuzzer.sh FUZZER SEEDS SECONDS WORK — one bounded libFuzzer run from the seed corpus.
# New inputs go to WORK/corpus (never into the source tree); a crash, leak, timeout or UBSan
# finding leaves its input in WORK/artifacts and fails the run (libFuzzer's exit status).
set -eu
fuzzer=$1 seeds=$2 seconds=$3 work=$4
rm -rf "$work"
mkdir -p "$work/corpus" "$work/artifacts"
exec "$fuzzer" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
  -artifact_prefix="$work/artifacts/" "$work/corpus" "$seeds"

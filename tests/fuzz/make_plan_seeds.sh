#!/bin/sh
# make_plan_seeds.sh — regenerates corpus/plan from the text-format plans below (protoc
# --encode), each prefixed with the byte fuzz_plan reads as the message kind (0 Plan,
# 1 BuildPlanRequest, 2 CreateSessionRequest). Run from tests/fuzz.
set -eu
proto=../../proto
out=corpus/plan
encode() {  # encode KIND MESSAGE NAME TEXT
  { printf "\\$(printf %03o "$1")"; printf '%s\n' "$4" | protoc --encode="$2" -I "$proto" "$proto/brrdf/v1/session.proto"; } > "$out/$3"
}
encode 0 brrdf.v1.Plan full-paper 'strategy: FULL turntable_deg: [20, 50, 80] bracket { kind: FIXED exposures_us: [1000, 4000, 16000] }'
encode 0 brrdf.v1.Plan pca-steered 'strategy: PCA_STEERED turntable_deg: [10, 20, 30, 40, 50] basis_deg: [10, 50] pairs_per_angle: 8'
encode 0 brrdf.v1.Plan ours-metered 'strategy: OURS turntable_deg: [10, 40, 70] basis_deg: [10] bracket { kind: METERED exposures_us: [1000, 8000, 64000] snr: 50 floor_fraction: 0.05 } target_rest_db: 40 target_highlight_db: 35'
encode 0 brrdf.v1.Plan custom-led 'strategy: CUSTOM steps { turntable_deg: 30 pair { excitation_nm: 365 emission_nm: 450 } bracket { kind: FIXED exposures_us: [2000] } } steps { turntable_deg: 60 pair { excitation_nm: 500 emission_nm: 500 } bracket { kind: FIXED exposures_us: [1000, 3000] } }'
encode 0 brrdf.v1.Plan calibration-grid 'strategy: CALIBRATION turntable_deg: [20, 50] grid { excitation_first_nm: 400 excitation_last_nm: 480 excitation_step_nm: 40 emission_first_nm: 400 emission_last_nm: 520 emission_step_nm: 40 } table_resolution: 8'
encode 1 brrdf.v1.BuildPlanRequest build-full 'strategy: FULL first_deg: 5 last_deg: 170 step_deg: 5'
encode 1 brrdf.v1.BuildPlanRequest build-ours 'strategy: OURS first_deg: 10 last_deg: 150 step_deg: 20 basis_deg: [10, 90]'
encode 2 brrdf.v1.CreateSessionRequest create 'name: "night 1" material: "fluorescent-orange" plan { strategy: FULL turntable_deg: [45] uncalibrated: true }'

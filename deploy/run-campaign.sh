#!/usr/bin/env bash
# run-campaign.sh — the paper's measurement plan through the product, once per strategy, scored
# against the simulator's ground truth (docs/campaign.md).
#
#   deploy/run-campaign.sh [--material NAME|FILE.toml] [--quick] [--out DIR] [--measure-full]
#                          [--seed N] [--camera-address 127.0.0.X] [--angle-step DEG]
#                          [--imperfect[=LIST]]
#
# brrdf-sim (stepped clock: rig time only by device busy time) and brrdfd on private loopback
# ports, driven by brrdfctl: first a CALIBRATION plan with brrdf-sim showing the Spectralon (the
# simulator shows one material per process: it is restarted with the sample, brrdfd keeps its
# storage and so the calibration), then FULL estimated (or measured with --measure-full), PCA_STEERED k = 5,
# PCA_STEERED_METERED k = 5 and OURS each captured to DONE; build/tools/campaign/brrdf-campaign
# scores each session file; tools/campaign/summarize.py writes summary.json and index.md and
# prints the headline. Everything goes to DIR/<material>/ (default DIR: out/campaign).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
PY=/usr/bin/python3   # the one with h5py / grpc (docs); plain python3 may lack them

usage() {
  sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'
  cat <<'EOF'

Options:
  --material NAME|FILE  a material of simulator/materials (default fluorescent-orange) or any
                        material file (docs/materials.md)
  --quick               7 angles 5…155° by 25° (basis 5/80/155°) at 170×128 px: a few minutes
  --out DIR             output root (default out/campaign); results in DIR/<material>/
  --measure-full        also capture FULL (full run: ~76 500 frames) instead of only estimating
                        it; also BRRDF_CAMPAIGN_MEASURE_FULL=1
  --seed N              brrdf-sim's noise seed (default 1)
  --angle-step DEG      the full plan's angles 5…150° by DEG instead of 5 (e.g. 15: 10 angles
                        5…140°, basis 5/65/140° — the grid angle nearest 70° as the middle one);
                        how the daemon's memory grows with the angles (docs/campaign.md)
  --imperfect[=LIST]    the rig with a lab's imperfections (docs/simulator.md "The rig's
                        imperfections"); LIST picks some, comma-separated, of: gain (PRNU,
                        vignetting), dark (DSNU, hot pixels), warmup, glare, drift, sidelobes
                        (default all); results in DIR/<material>+imperfect[-LIST]/
  --camera-address A    where brrdf-sim serves its GigE camera (default 127.0.0.2; see
                        docs/campaign.md "Where the rig is served")
Environment: BRRDF_BUILD_JOBS (build parallelism, default: all cores),
             BRRDF_CAMPAIGN_CAPTURE_TIMEOUT_S (wall-time bound of one capture).
EOF
}

die() { echo "run-campaign: $*" >&2; exit 2; }

material=fluorescent-orange
quick=0
out_root=out/campaign
measure_full=${BRRDF_CAMPAIGN_MEASURE_FULL:-0}
seed=1
camera_address=127.0.0.2
angle_step=
imperfect=
orig_args=("$@")
while [ $# -gt 0 ]; do
  case "$1" in
    --material) [ $# -ge 2 ] || die "--material needs a value"; material=$2; shift 2 ;;
    --material=*) material=${1#*=}; shift ;;
    --quick) quick=1; shift ;;
    --out) [ $# -ge 2 ] || die "--out needs a value"; out_root=$2; shift 2 ;;
    --out=*) out_root=${1#*=}; shift ;;
    --measure-full) measure_full=1; shift ;;
    --seed) [ $# -ge 2 ] || die "--seed needs a value"; seed=$2; shift 2 ;;
    --camera-address) [ $# -ge 2 ] || die "--camera-address needs a value"; camera_address=$2; shift 2 ;;
    --angle-step) [ $# -ge 2 ] || die "--angle-step needs a value"; angle_step=$2; shift 2 ;;
    --imperfect) imperfect=gain,dark,warmup,glare,drift,sidelobes; shift ;;
    --imperfect=*) imperfect=${1#*=}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
done
[[ $seed =~ ^[0-9]+$ ]] || die "--seed must be a whole number, got '$seed'"
if [ -n "$angle_step" ]; then
  [[ $angle_step =~ ^[0-9]+$ ]] && [ "$angle_step" -ge 1 ] && [ "$angle_step" -le 72 ] ||
    die "--angle-step must be a whole number of degrees 1…72 (at least 3 angles in 5…150°), got '$angle_step'"
  [ "$quick" = 0 ] || die "--angle-step is for the full plan; --quick has its own 7 angles"
fi
[[ $camera_address =~ ^127\.[0-9]+\.[0-9]+\.[0-9]+$ ]] ||
  die "--camera-address must be a loopback address 127.x.y.z, got '$camera_address'"
[ "$measure_full" = 1 ] || measure_full=0

# --- 1. build (skipped inside the private network namespace: already done outside) -----------
if [ -z "${BRRDF_CAMPAIGN_NETNS:-}" ]; then
  # One build at a time: two campaigns started together would otherwise relink a binary the
  # other is starting ("Text file busy").
  mkdir -p build
  (
    flock 9
    [ -f build/build.ninja ] || cmake -S . -B build -G Ninja
    cmake --build build -j "${BRRDF_BUILD_JOBS:-$(nproc)}" --target brrdf-sim brrdfd brrdfctl brrdf-campaign
  ) 9>build/.campaign-build.lock
  # What was built: the commit, and the tracked files that differ from it (summary.json "source").
  export BRRDF_CAMPAIGN_COMMIT=$(git rev-parse HEAD 2>/dev/null || echo unknown)
  export BRRDF_CAMPAIGN_MODIFIED=$(git status --porcelain --untracked-files=no 2>/dev/null | awk '{print $NF}' | tr '\n' ' ')
fi
sim=$repo/build/simulator/brrdf-sim
daemon=$repo/build/daemon/brrdfd
ctl=$repo/build/client/brrdfctl
tool=$repo/build/tools/campaign/brrdf-campaign

# --- the material, checked before anything is started -----------------------------------------
if [[ $material == */* || $material == *.toml ]]; then
  [ -f "$material" ] || die "material file '$material' does not exist"
  material=$(realpath "$material")
  label=$(basename "$material" .toml)
else
  label=$material
fi
[[ $label =~ ^[A-Za-z0-9._+-]+$ ]] || die "material label '$label' must be letters, digits, . _ + -"
if [ -n "$imperfect" ]; then
  IFS=, read -ra imperfections <<<"$imperfect"
  [ ${#imperfections[@]} -gt 0 ] || die "--imperfect= needs at least one of gain, dark, warmup, glare, drift, sidelobes"
  for effect in "${imperfections[@]}"; do
    case "$effect" in gain|dark|warmup|glare|drift|sidelobes) ;;
      *) die "--imperfect: unknown imperfection '$effect' (gain, dark, warmup, glare, drift, sidelobes)" ;; esac
  done
  if [ "$imperfect" = gain,dark,warmup,glare,drift,sidelobes ]; then label=$label+imperfect
  else label=$label+imperfect-${imperfect//,/-}; fi
fi
if ! material_name=$("$tool" check --material "$material" 2>&1); then
  echo "$material_name" >&2
  die "the material cannot be used (nothing was started)"
fi

# --- where the rig is served -------------------------------------------------------------------
# One GigE Vision camera per IP address on a host: the tests' and a default brrdf-sim's camera is
# on 127.0.0.1, so the campaign's is on another loopback address. brrdf-sim needs that address on
# an interface. If the host has none, re-run inside a private network namespace whose lo carries
# it (root only; nothing on the host changes, and no port of the host is used either).
if [ -z "${BRRDF_CAMPAIGN_NETNS:-}" ] && [ "$camera_address" != 127.0.0.1 ] &&
   ! ip -4 -o addr show 2>/dev/null | grep -q "inet $camera_address/"; then
  if [ "$(id -u)" = 0 ] && unshare --net true 2>/dev/null; then
    echo "run-campaign: $camera_address is on no interface here: running in a private network namespace"
    exec env BRRDF_CAMPAIGN_NETNS=1 unshare --net -- "$0" "${orig_args[@]}"
  fi
  echo "run-campaign: WARNING: $camera_address is on no interface and no private network namespace can be" \
       "made (needs root); serving the camera on 127.0.0.1 — do not run the camera tests (ctest resource" \
       "'gige') or another brrdf-sim meanwhile" >&2
  camera_address=127.0.0.1
fi
if [ -n "${BRRDF_CAMPAIGN_NETNS:-}" ]; then
  ip link set lo up
  ip -4 -o addr show dev lo | grep -q "inet $camera_address/" || ip addr add "$camera_address/8" dev lo
fi

# Ports: none of a default brrdf-sim (1502, 7101–7103, 7199), brrdfd (50151) or the tests (they
# take ephemeral ports, ≥ 32768).
port_modbus=1602 port_illum=7301 port_detect=7302 port_wheel=7303 port_control=7399 port_daemon=50351
for p in $port_modbus $port_illum $port_detect $port_wheel $port_control $port_daemon; do
  if (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
    die "127.0.0.1:$p is already in use (another campaign running?); nothing was started"
  fi
done

# --- the plan -----------------------------------------------------------------------------------
if [ "$quick" = 1 ]; then
  width=170 height=128 first=5 last=155 step=25 basis=5,80,155 capture_timeout=600
else
  width=255 height=192 first=5 last=150 step=5 basis=5,70,150 capture_timeout=3600
  if [ -n "$angle_step" ]; then
    step=$angle_step
    last=$((first + step * ((150 - first) / step)))
    middle=$((first + step * ((70 - first + step / 2) / step)))
    basis=$first,$middle,$last
  fi
fi
capture_timeout=${BRRDF_CAMPAIGN_CAPTURE_TIMEOUT_S:-$capture_timeout}
[ "$measure_full" = 1 ] && [ "$quick" = 0 ] && full_timeout=$((capture_timeout * 4)) || full_timeout=$capture_timeout
angles=(--first "$first" --last "$last" --step "$step")

dir=$(realpath -m "$out_root/$label")
mkdir -p "$dir"
rm -rf "$dir/storage" "$dir/reports" "$dir/captures" "$dir/logs"   # a re-run replaces the last one
mkdir -p "$dir/storage" "$dir/reports" "$dir/captures" "$dir/logs"
rm -f "$dir/summary.json" "$dir/index.md" "$dir/scores.json"

# --imperfect: a lab's rig, the typical values of docs/simulator.md "The rig's imperfections".
camera_imperfections= rig_imperfections=
has_imperfection() { [[ ",$imperfect," == *",$1,"* ]]; }
if has_imperfection gain; then camera_imperfections+=$'prnu_rms = 0.01\nvignetting_at_corner = 0.1\n'; fi
if has_imperfection dark; then
  camera_imperfections+=$'dsnu_rms = 0.3\nhot_pixel_fraction = 2e-4\nhot_pixel_dark_current_e_per_s = 2000\n'
fi
if has_imperfection warmup; then
  camera_imperfections+=$'warm_up_kelvin = 3\nwarm_up_time_constant_s = 1800\nblack_level_dn_per_kelvin = 2\n'
fi
if has_imperfection glare; then camera_imperfections+=$'stray_light_fraction = 3e-4\n'; fi
if has_imperfection drift; then
  rig_imperfections+=$'\n[source]\ndrift_per_hour = -0.003\nwander_amplitude = 0.002\nwander_period_s = 900\n'
fi
if has_imperfection sidelobes; then
  for filter in illumination_filter detection_filter; do
    rig_imperfections+=$'\n['$filter$']\nside_lobe_level = 0.02\nside_lobe_offset_fwhm = 2.5\n'
  done
fi
cat >"$dir/sim-rig.toml" <<EOF
# brrdf-sim rig config of this campaign (docs/simulator.md "Rig config"): the default rig at a
# reduced camera resolution (the intrinsics scale with the width, as the daemon's do), on private ports.
[camera]
width_px = $width
height_px = $height
$camera_imperfections

[ports]
modbus_tcp = $port_modbus
illumination_filter_tcp = $port_illum
detection_filter_tcp = $port_detect
wheel_tcp = $port_wheel
camera_interface = "$camera_address"
$rig_imperfections
EOF

sed -e "s|127.0.0.1:1502|127.0.0.1:$port_modbus|" -e "s|127.0.0.1:7101|127.0.0.1:$port_illum|" \
    -e "s|127.0.0.1:7102|127.0.0.1:$port_detect|" -e "s|127.0.0.1:7103|127.0.0.1:$port_wheel|" \
    -e "s|gige://127.0.0.1|gige://$camera_address|" \
    -e "1,2c# hal rig config of this campaign: deploy/rig/sim.toml with the campaign's ports and camera address\n# (written by deploy/run-campaign.sh)." \
    deploy/rig/sim.toml >"$dir/hal-rig.toml"
grep -q "sensor_width_px = 1360 " "$dir/hal-rig.toml" && grep -q "gige://$camera_address\"" "$dir/hal-rig.toml" &&
  grep -q "127.0.0.1:$port_modbus" "$dir/hal-rig.toml" || die "deploy/rig/sim.toml changed shape: cannot derive the hal rig config"

unix_socket=$dir/storage/brrdfd.sock
[ ${#unix_socket} -lt 100 ] || unix_socket=/tmp/brrdf-campaign-$$.sock
cat >"$dir/brrdfd.toml" <<EOF
# brrdfd config of this campaign (written by deploy/run-campaign.sh; docs/daemon.md).
[rig]
config = "hal-rig.toml"

[storage]
dir = "storage"
frame_compression = "none"
min_free_mb = 512

[listen]
tcp = "127.0.0.1:$port_daemon"
unix = "$unix_socket"

[capture]
table_resolution = 32
retries = 2
auto_resume = false

EOF
# [sensor] and [timing] exactly as deploy/brrdfd-sim.toml has them.
awk '/^\[/{keep = ($0 ~ /^\[(sensor|timing)\]/)} keep' deploy/brrdfd-sim.toml >>"$dir/brrdfd.toml"
grep -q '^\[sensor\]' "$dir/brrdfd.toml" && grep -q '^\[timing\]' "$dir/brrdfd.toml" ||
  die "deploy/brrdfd-sim.toml has no [sensor]/[timing]"

"$tool" check --material "$material" --sim-rig "$dir/sim-rig.toml" >/dev/null || die "the rig config written is not valid"

# --- 3. start the rig and the daemon; always stop both ----------------------------------------
sim_pid= daemon_pid=
stop_all() {
  local p
  for p in $daemon_pid $sim_pid; do
    if kill -0 "$p" 2>/dev/null; then
      kill "$p" 2>/dev/null || true
      for _ in $(seq 100); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$p" 2>/dev/null || true
    fi
  done
  wait 2>/dev/null || true
  [ "$unix_socket" = "$dir/storage/brrdfd.sock" ] || rm -f "$unix_socket"
}
trap stop_all EXIT
trap 'exit 130' INT TERM

sim_status() { echo status | timeout 5 socat -t1 - "TCP:127.0.0.1:$port_control" 2>/dev/null || true; }
fail_with_log() {  # what, log file
  echo "run-campaign: $1; the last lines of $2:" >&2
  tail -n 30 "$2" >&2 || true
  exit 1
}

echo "run-campaign: $label (material $material_name), ${width}×${height} px, seed $seed, out $dir"
# brrdf-sim serving MATERIAL (seed SEED; logs with SUFFIX) and brrdfd on it, every device connected.
start_rig() {  # material, seed, log suffix
  "$sim" --material "$1" --rig "$dir/sim-rig.toml" --clock stepped --no-pty --seed "$2" \
    --control-port "$port_control" >"$dir/logs/brrdf-sim$3.log" 2>&1 &
  sim_pid=$!
  for _ in $(seq 100); do   # ≤ 20 s
    kill -0 "$sim_pid" 2>/dev/null || fail_with_log "brrdf-sim exited at start" "$dir/logs/brrdf-sim$3.log"
    [[ $(sim_status) == "ok "* ]] && break
    sleep 0.2
  done
  [[ $(sim_status) == "ok "* ]] || fail_with_log "brrdf-sim did not answer on its control port $port_control within 20 s" "$dir/logs/brrdf-sim$3.log"

  "$daemon" --config "$dir/brrdfd.toml" >"$dir/logs/brrdfd$3.log" 2>&1 &
  daemon_pid=$!
  export BRRDF_SERVER=127.0.0.1:$port_daemon
  unset BRRDF_TOKEN BRRDF_TLS_CA BRRDF_TLS BRRDF_LEASE
  export BRRDF_CONFIG=/dev/null
  ready=0
  for _ in $(seq 150); do   # ≤ 30 s: the daemon answers and every device is connected
    kill -0 "$daemon_pid" 2>/dev/null || fail_with_log "brrdfd exited at start" "$dir/logs/brrdfd$3.log"
    if "$ctl" --timeout 2 status --json >"$dir/logs/status$3.json" 2>/dev/null &&
       "$PY" -c 'import json,sys; d=json.load(open(sys.argv[1]))["devices"]; sys.exit(0 if d and all(x.get("connected") for x in d) else 1)' \
         "$dir/logs/status$3.json"; then
      ready=1; break
    fi
    sleep 0.2
  done
  if [ "$ready" != 1 ]; then
    why=$("$PY" -c 'import json,sys
try: d = json.load(open(sys.argv[1]))["devices"]
except Exception: print("brrdfctl status got no answer"); sys.exit()
print("; ".join(x["name"] + ": " + (x.get("error") or "not connected") for x in d if not x.get("connected")))' "$dir/logs/status$3.json" 2>/dev/null)
    fail_with_log "brrdfd did not come up with every device connected within 30 s ($why)" "$dir/logs/brrdfd$3.log"
  fi
  echo "run-campaign: brrdf-sim ($1, pid $sim_pid) and brrdfd (pid $daemon_pid) up; rig and daemon on 127.0.0.1, camera on $camera_address"
}

# --- 4a. calibrate first (docs/calibration.md): the Spectralon on the rig, a CALIBRATION plan over
# the paper's pairs at three angles, on another seed. brrdfd keeps the calibration in its storage;
# every capture below is then calibrated with it, its table in sr⁻¹ and scored as it stands.
start_rig spectralon $((seed + 1)) -calibration
cal_base=$dir/captures/calibration
echo "run-campaign: calibration (brrdfctl capture --sample spectralon --plan calibration --first 20 --last 80 --step 30): capturing …"
cal_rc=0
timeout "$capture_timeout" "$ctl" capture --sample spectralon --name "campaign calibration" --plan calibration \
  --first 20 --last 80 --step 30 --follow --json >"$cal_base.ndjson" 2>"$cal_base.stderr" || cal_rc=$?
cal_id=$("$PY" -c 'import json,sys
for line in open(sys.argv[1]):
    line = line.strip()
    if line.startswith("{\"session\""): print(json.loads(line)["session"]["id"]); break' "$cal_base.ndjson" 2>/dev/null || true)
[ -z "$cal_id" ] || "$ctl" show "$cal_id" --json >"$cal_base.session.json" 2>>"$cal_base.stderr" || true
if [ "$cal_rc" != 0 ] || ! ls "$dir/storage/calibrations/"*.h5 >/dev/null 2>&1; then
  fail_with_log "the calibration did not finish (brrdfctl exit $cal_rc: $(tail -n 1 "$cal_base.stderr"))" "$dir/logs/brrdfd-calibration.log"
fi
echo "run-campaign: calibration $cal_id written: $(ls "$dir/storage/calibrations/")"
stop_all

# --- 4b. the sample on the same rig, the same daemon storage
start_rig "$material" "$seed" ""

# --- 4c. the paper's plan, per strategy ----------------------------------------------------------
"$ctl" plan full "${angles[@]}" --estimate --json >"$dir/captures/full.estimate.json" ||
  fail_with_log "brrdfctl plan full --estimate failed" "$dir/logs/brrdfd.log"

failures=()
run_capture() {  # key, brrdfctl strategy, timeout, extra plan flags…
  local key=$1 strategy=$2 bound=$3; shift 3
  local base=$dir/captures/$key rc=0 t0 t1 id
  "$ctl" plan "$strategy" "${angles[@]}" "$@" --estimate --json >"$base.estimate.json" || {
    failures+=("$key: the plan was refused"); return 0; }
  echo "run-campaign: $key (brrdfctl capture --plan $strategy ${angles[*]}${*:+ $*}): capturing …"
  sim_status >"$base.sim-before.txt"
  t0=$(date +%s.%N)
  timeout "$bound" "$ctl" capture --sample "$label" --name "campaign $label $key" --plan "$strategy" \
    "${angles[@]}" "$@" --follow --json >"$base.ndjson" 2>"$base.stderr" || rc=$?
  t1=$(date +%s.%N)
  sim_status >"$base.sim-after.txt"
  id=$("$PY" -c 'import json,sys
for line in open(sys.argv[1]):
    line = line.strip()
    if line.startswith("{\"session\""): print(json.loads(line)["session"]["id"]); break' "$base.ndjson" 2>/dev/null || true)
  if [ "$rc" = 124 ] && [ -n "$id" ]; then
    "$ctl" cancel "$id" --reason "run-campaign: not done within $bound s of wall time" >/dev/null 2>&1 || true
  fi
  [ -z "$id" ] || "$ctl" show "$id" --json >"$base.session.json" 2>>"$base.stderr" || true
  printf '{"key": "%s", "strategy": "%s", "exit_code": %s, "wall_s": %s, "timeout_s": %s, "session_id": "%s"}\n' \
    "$key" "$strategy" "$rc" "$("$PY" -c "print($t1 - $t0)")" "$bound" "$id" >"$base.run.json"
  if [ "$rc" != 0 ]; then
    failures+=("$key: brrdfctl capture exited $rc$([ "$rc" = 124 ] && echo " (wall-time bound $bound s)") — $(tail -n 2 "$base.stderr" | tr '\n' ' ')")
  fi
  echo "run-campaign: $key: exit $rc, $("$PY" -c "print(f'{$t1 - $t0:.1f}')") s wall"
}

[ "$measure_full" = 1 ] && run_capture full full "$full_timeout"
run_capture paper pca "$capture_timeout" --basis "$basis" --pairs-per-angle 5
run_capture paper_metered pca-metered "$capture_timeout" --basis "$basis" --pairs-per-angle 5
run_capture ours ours "$capture_timeout" --basis "$basis" --pairs-per-angle 0

# The daemon's peak resident set, just before it is stopped.
rss_kb=$(awk '/^VmHWM:/{print $2}' "/proc/$daemon_pid/status" 2>/dev/null || echo 0)
stop_all
trap - EXIT

# --- 5. score, reports, summary ----------------------------------------------------------------
score_args=()
for key in full paper paper_metered ours; do
  [ -f "$dir/captures/$key.session.json" ] || continue
  file=$("$PY" -c 'import json,sys; s=json.load(open(sys.argv[1])); print(s["file_path"] if s["state"]=="DONE" else "")' \
    "$dir/captures/$key.session.json")
  [ -n "$file" ] || continue
  [[ $file == /* ]] || file=$dir/$file
  file=$(realpath "$file")
  score_args+=("$key=$file")
  "$ctl" report "$file" -o "$dir/reports/$key" --truth "$material" --sim-rig "$dir/sim-rig.toml" --json >"$dir/reports/$key.json" 2>"$dir/reports/$key.stderr" ||
    failures+=("$key: brrdfctl report failed: $(tail -n 1 "$dir/reports/$key.stderr")")
done
if [ ${#score_args[@]} -gt 0 ]; then
  "$tool" score --material "$material" --sim-rig "$dir/sim-rig.toml" "${score_args[@]}" >"$dir/scores.json" ||
    failures+=("brrdf-campaign score failed")
fi

printf '%s\n' "${failures[@]+"${failures[@]}"}" >"$dir/failures.txt"
"$PY" tools/campaign/summarize.py --dir "$dir" --material "$material_name" --label "$label" \
  --resolution "${width}x${height}" --seed "$seed" --rss-kb "${rss_kb:-0}" --quick "$quick" \
  --camera-address "$camera_address" --netns "${BRRDF_CAMPAIGN_NETNS:-0}" \
  --commit "${BRRDF_CAMPAIGN_COMMIT:-unknown}" --modified "${BRRDF_CAMPAIGN_MODIFIED:-}" \
  --plan "angles $first…$last° by $step°, basis $basis°, k = 5 (pca, pca-metered), OURS k from the data"

if [ ${#failures[@]} -gt 0 ]; then
  echo "run-campaign: ${#failures[@]} problem(s):" >&2
  printf '  %s\n' "${failures[@]}" >&2
  exit 1
fi

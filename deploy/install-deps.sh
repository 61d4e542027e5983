#!/usr/bin/env bash
# install-deps.sh — the one list of every Debian 12 package brrdf needs (build, run, test, bench).
# Idempotent: packages already present are skipped by apt; safe to run on every CI start.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git
  # numerical core
  libeigen3-dev
  # API: gRPC + protobuf (C++ and the Python stubs)
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  # devices: Modbus, USB (FTDI + raw libusb), GenICam camera
  libmodbus-dev libusb-1.0-0-dev libftdi1-dev libaravis-dev aravis-tools aravis-tools-cli socat
  # storage
  libhdf5-dev hdf5-tools hdf5-filter-plugin hdf5-filter-plugin-blosc-serial
  # logging, formatting, CLI, config
  libspdlog-dev libfmt-dev libcli11-dev libtomlplusplus-dev
  # images
  libpng-dev libopenexr-dev
  # tests and benchmarks
  catch2 libbenchmark-dev umockdev libumockdev-dev tmux
  # fuzzing: clang's libFuzzer and sanitizer runtimes (tests/fuzz, build-fuzz/)
  clang-14 libclang-rt-14-dev
  # service and package: sd_notify / journal, man pages from --help, completion, unit checks
  libsystemd-dev help2man bash-completion systemd dpkg-dev
  # TLS: libssl for the daemon and client, the openssl tool for the tests' certificates
  libssl-dev openssl
  # Python side: scripting, independent Modbus peer, charts, reading results
  python3 python3-numpy python3-h5py python3-pymodbus python3-serial-asyncio python3-grpcio python3-protobuf
  python3-grpc-tools
  python3-matplotlib
  # the report page checked in a real browser (tests/client/check_report_page.py)
  chromium chromium-driver python3-selenium
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"

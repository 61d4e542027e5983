#!/usr/bin/env bash
# test_completion.sh COMPLETION_SCRIPT BRRDFCTL_DIR — what bash offers for a few command lines.
set -uo pipefail
# shellcheck disable=SC1090
source "$1"
export PATH="$2:$PATH"
fail=0
complete_line() {  # words… ; the last word is the one being completed
  COMP_WORDS=("$@")
  COMP_CWORD=$((${#COMP_WORDS[@]} - 1))
  COMPREPLY=()
  _brrdfctl
  echo "${COMPREPLY[*]}"
}
expect() {  # expected, words…
  local want=$1; shift
  local got
  got=$(complete_line "$@")
  if [ "$got" != "$want" ]; then
    echo "FAILED: '$*' completes to '$got', expected '$want'"; fail=1
  else
    echo "ok: '$*' → '$got'"
  fi
}
expect "status" brrdfctl sta
expect "capture cancel" brrdfctl ca
expect "--follow" brrdfctl capture --fol
expect "--server" brrdfctl --ser
expect "full pca pca-metered ours calibration" brrdfctl plan ""
expect "status" brrdfctl --server 127.0.0.1:1 stat
expect "--estimate" brrdfctl plan ours --est
expect "ours" brrdfctl capture --plan ou
# A subcommand brrdfctl does not have is not offered.
expect "" brrdfctl bogu
exit $fail

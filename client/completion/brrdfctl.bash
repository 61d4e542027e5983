# bash completion for brrdfctl — subcommands and options read from brrdfctl's own --help (so
# they never drift from the binary), session ids from the daemon for the commands taking one.
# Installed to /usr/share/bash-completion/completions/brrdfctl; from a checkout:
#   source client/completion/brrdfctl.bash

_brrdfctl_help_words() {  # $1: "options" or "subcommands"; the rest: the command line to ask
  local what=$1; shift
  "$@" --help 2>/dev/null | awk -v what="$what" '
    /^Positionals:/ { section = "positionals"; next }
    /^Options:/ { section = "options"; next }
    /^Subcommands:/ { section = "subcommands"; next }
    /^[^ ]/ { section = "" }
    section == "options" && what == "options" && $1 ~ /^-/ {
      n = split($1, names, ","); for (i = 1; i <= n; ++i) if (names[i] ~ /^-/) print names[i] }
    section == "subcommands" && what == "subcommands" && NF > 0 { print $1 }
    section == "positionals" && what == "subcommands" && match($0, /:\{[^}]*\}/) {
      n = split(substr($0, RSTART + 2, RLENGTH - 3), choices, ","); for (i = 1; i <= n; ++i) print choices[i] }'
}

_brrdfctl() {
  local cur=${COMP_WORDS[COMP_CWORD]} prog=${COMP_WORDS[0]}
  local -a globals=() command=("$prog")
  local sub="" i word
  local top_subcommands
  top_subcommands=$(_brrdfctl_help_words subcommands "$prog")
  # The first word that is a subcommand; the global options before it go to every query.
  for ((i = 1; i < COMP_CWORD; ++i)); do
    word=${COMP_WORDS[i]}
    if [ -z "$sub" ] && [[ " $(echo $top_subcommands) " == *" $word "* ]]; then
      sub=$word
    elif [ -z "$sub" ]; then
      case $word in
        --server|--token|--tls-ca|--config|--lease|--name-as|--timeout)
          globals+=("$word" "${COMP_WORDS[i + 1]}"); ((++i)) ;;
      esac
    fi
  done
  case ${COMP_WORDS[COMP_CWORD - 1]} in
    --config|--tls-ca|-o|--out|--output) COMPREPLY=($(compgen -f -- "$cur")); return ;;
    --plan) COMPREPLY=($(compgen -W "full pca pca-metered ours calibration" -- "$cur") $(compgen -f -X '!*.json' -- "$cur")); return ;;
  esac
  if [ -z "$sub" ]; then
    if [[ $cur == -* ]]; then
      COMPREPLY=($(compgen -W "$(_brrdfctl_help_words options "$prog")" -- "$cur"))
    else
      COMPREPLY=($(compgen -W "$top_subcommands" -- "$cur"))
    fi
    return
  fi
  if [[ $cur == -* ]]; then
    COMPREPLY=($(compgen -W "$(_brrdfctl_help_words options "$prog" "$sub")" -- "$cur"))
    return
  fi
  case $sub in
    show|pause|resume|cancel|fetch)  # a session id, asked of the daemon (1 s at most)
      local ids
      ids=$("$prog" "${globals[@]}" --timeout 1 --json sessions 2>/dev/null |
            /usr/bin/python3 -c 'import json, sys
for s in json.load(sys.stdin).get("sessions", []): print(s["id"])' 2>/dev/null)
      COMPREPLY=($(compgen -W "$ids" -- "$cur")) ;;
    render|report)
      COMPREPLY=($(compgen -f -X '!*.h5' -- "$cur") $(compgen -d -- "$cur")) ;;
    *)
      COMPREPLY=($(compgen -W "$(_brrdfctl_help_words subcommands "$prog" "$sub")" -- "$cur")) ;;
  esac
}
complete -F _brrdfctl brrdfctl

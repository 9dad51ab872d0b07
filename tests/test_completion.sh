#!/usr/bin/env bash
# test_completion.sh COMPLETION_FILE LAUNCHER — source the bash completion of tandem and
# complete as a person would press Tab: subcommand prefixes, config's words, a subcommand's flags
# (from its --help) and files. LAUNCHER is what COMP_WORDS[0] names (tools/tandem, or the
# installed tandem).
set -euo pipefail
completion="$1" launcher="$2"
# shellcheck source=/dev/null
source "$completion"
failures=0

# expect WORDS... -- WANT...: completing the last of WORDS offers (at least) every WANT
expect() {
  local words=() want=() w
  while [ "$1" != -- ]; do words+=("$1"); shift; done
  shift
  want=("$@")
  COMP_WORDS=("$launcher" "${words[@]}")
  COMP_CWORD=${#words[@]}
  COMPREPLY=()
  _tandem
  for w in "${want[@]}"; do
    if ! printf '%s\n' "${COMPREPLY[@]}" | grep -qxF -- "$w"; then
      echo "FAIL: tandem ${words[*]}<Tab> offers '${COMPREPLY[*]}', not $w"
      failures=$((failures + 1))
    fi
  done
}
# expect_only WORDS... -- WANT...: exactly WANT
expect_only() {
  expect "$@"
  local words=()
  while [ "$1" != -- ]; do words+=("$1"); shift; done
  shift
  if [ "${#COMPREPLY[@]}" -ne $# ]; then
    echo "FAIL: tandem ${words[*]}<Tab> offers '${COMPREPLY[*]}', want only '$*'"
    failures=$((failures + 1))
  fi
}

expect_only si -- sim
expect_only rep -- replay report
expect s -- sim setup spy status
expect '' -- sim eval info export replay config help
expect_only --v -- --version
expect_only config s -- show
expect_only config '' -- describe show
expect_only help exp -- experiment export
expect sim --d -- --duration
expect sim - -- --out --duration --nodes --set --exclude --config
expect eval --j -- --json
expect replay --i -- --in
expect record --w -- --with-images
expect config show --s -- --set
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
touch "$dir/run.lcm" "$dir/other.txt"
expect info "$dir/ru" -- "$dir/run.lcm"

[ "$failures" -eq 0 ] && echo "completion: ok ($completion)"
[ "$failures" -eq 0 ]

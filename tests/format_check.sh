#!/usr/bin/env bash
# Every tracked C++ file is formatted as .clang-format says (clang-format-14 --dry-run).
# Fix with: git ls-files '*.cpp' '*.hpp' | xargs clang-format-14 -i
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
FMT="$(command -v clang-format-14 || command -v clang-format || true)"
if [[ -z "$FMT" ]]; then echo "format_check: clang-format-14 not installed" >&2; exit 1; fi
if git rev-parse --git-dir >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files '*.cpp' '*.hpp' '*.h')
else  # a source tarball: every C++ file outside build folders
  mapfile -t files < <(find common services tools tests -name '*.cpp' -o -name '*.hpp' -o -name '*.h' | sort)
fi
bad=0
for f in "${files[@]}"; do
  if ! "$FMT" --dry-run -Werror "$f" >/dev/null 2>&1; then echo "not formatted: $f"; bad=$((bad + 1)); fi
done
echo "format_check: ${#files[@]} files, $bad not formatted"
[[ $bad -eq 0 ]]

#!/usr/bin/env bash
# config_reference_check.sh BUILD_DIR — docs/config.md is what the loader checks: regenerated
# from the parse functions (tandem_config describe) into the build folder and compared with the
# committed file. A key added without a meaning or unit fails here (describe refuses), and so
# does any key, range or default changed without regenerating the reference:
#   build/bin/tandem_config describe > docs/config.md
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
fresh="$1/config.md"
if ! "$1/bin/tandem_config" describe >"$fresh"; then
  echo "FAIL: tandem_config describe failed (an undocumented key?)"
  exit 1
fi
if ! diff -u "$ROOT/docs/config.md" "$fresh"; then
  echo "FAIL: docs/config.md is stale; regenerate it: $1/bin/tandem_config describe > docs/config.md"
  exit 1
fi
echo "docs/config.md matches the loader ($(grep -c '^| `' "$fresh") keys)"

#!/usr/bin/env bash
# The layering contract (.importlinter) with import-linter: model ← compilers ← UI/CLI ← farm,
# the two compilers independent, no bpy in the model or the RenderMan compiler, no import
# circles. The repository root is the package `rtc_terrain`, so lint-imports sees it through a
# link of that name in a private folder. Usage: bash tools/lint_imports.sh [ROOT]
set -euo pipefail
root=$(cd "${1:-$(dirname "${BASH_SOURCE[0]}")/..}" && pwd)
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
lint="${LINT_IMPORTS:-$here/.venv/bin/lint-imports}"
link_dir=$(mktemp -d)
trap 'rm -rf "$link_dir"' EXIT
ln -s "$root" "$link_dir/rtc_terrain"
cd "$root"
PYTHONPATH="$link_dir" "$lint" --no-cache .importlinter

#!/usr/bin/env bash
# Set-up for a fresh machine: creates (or reuses) a Python 3.11 virtual
# environment with the pinned packages of requirements.txt and links it as
# ./.venv. The environment lives in a cache folder keyed by the requirements'
# hash, so CI and later clones reuse it. Override its path with RTC_VENV.
#
# A second environment for Blender 4.2 LTS (requirements-bpy42.txt, linked as
# ./.venv-bpy42): `bash tools/setup.sh 4.2` or `RTC_BPY=4.2 bash tools/setup.sh`;
# override its path with RTC_VENV_BPY42. Without an argument nothing changes.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cache="${XDG_CACHE_HOME:-$HOME/.cache}/rtc-terrain"
bpy_line="${1:-${RTC_BPY:-}}"
case "$bpy_line" in
  ""|5.0|5.0.1)
    req="$root/requirements.txt"; link="$root/.venv"; prefix="venv-py311"
    override="${RTC_VENV:-}" ;;
  4.2|4.2.*)
    req="$root/requirements-bpy42.txt"; link="$root/.venv-bpy42"; prefix="venv-py311-bpy42"
    override="${RTC_VENV_BPY42:-}" ;;
  *)
    echo "setup: error: unknown bpy line '$bpy_line' (use 4.2, or nothing for 5.0.1)" >&2
    exit 2 ;;
esac
key=$(sha256sum "$req" | cut -c1-12)
venv="${override:-$cache/$prefix-$key}"

python=""
for candidate in python3.11 python3; do
  if command -v "$candidate" >/dev/null 2>&1 &&
     "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    python=$candidate; break
  fi
done
if [ -z "$python" ]; then
  echo "setup: error: Python 3.11 is needed (the bpy 4.2 and 5.0.1 wheels exist for 3.11 only)" >&2
  exit 1
fi

if [ ! -f "$venv/.rtc-complete" ]; then
  echo "setup: creating $venv (bpy is about 1 GB; this takes a few minutes once)" >&2
  rm -rf "$venv"
  mkdir -p "$(dirname "$venv")"
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  touch "$venv/.rtc-complete"
fi
ln -sfn "$venv" "$link"

#!/usr/bin/env bash
# A screenshot of a recording as the Rerun viewer opens it with sinterdem.rbl, headless.
#
# usage: scripts/replay_screenshot.sh RECORDING.rrd OUT.png
#
# Needs the viewer of the pinned version (pip install "rerun-sdk==0.36.3") and, for a machine
# without a display, Xvfb and Mesa's Vulkan driver (apt-get install xvfb mesa-vulkan-drivers):
# the viewer renders with Vulkan on llvmpipe; its GL backend and a plain X screen grab do not
# work there. The viewer takes the shot after loading and exits (it may print a panic as it
# closes; the file is written before).
set -euo pipefail
rrd="$1"
out="$2"
here="$(cd "$(dirname "$0")/.." && pwd)"
if [ -z "${DISPLAY:-}" ]; then
  Xvfb :99 -screen 0 1600x1000x24 >/dev/null 2>&1 &
  xvfb=$!
  trap 'kill $xvfb' EXIT
  export DISPLAY=:99
  sleep 2
fi
timeout 180 rerun "$rrd" "$here/sinterdem.rbl" --port 9877 --window-size 1600x1000 \
  --screenshot-to "$out" >/dev/null 2>&1 || true
test -s "$out"
echo "wrote $out"

#!/usr/bin/env bash
# What recording costs: the default NiAl run with its recorders (CSV, MCAP, Rerun at the default
# cadence) against the same run recording nothing. Prints both wall times and the ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/sinterdem"
t() { local s=$(date +%s.%N); "$@" > /dev/null; echo "$(date +%s.%N) - $s" | bc; }
on=$(t $bin run --quiet --out "$(mktemp -d)")
off=$(t $bin run --quiet --out "$(mktemp -d)" --set record.rerun=false --set record.mcap=false --set record.csv=false)
echo "with recordings: ${on} s, without: ${off} s, overhead: $(echo "scale=1; 100 * ($on - $off) / $off" | bc) %"

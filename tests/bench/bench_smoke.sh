#!/usr/bin/env bash
# ctest bench.script_smoke: scripts/bench in its quick mode, then its JSON checked for every key.
#   bench_smoke.sh SOURCE_DIR BIN_DIR OUT_DIR
set -euo pipefail
src=$1 bin=$2 out=$3
rm -rf "$out"
BENCH_BIN_DIR=$bin BENCH_OUT=$out "$src/scripts/bench" --smoke --no-setup
/usr/bin/python3 "$src/tests/bench/check_bench_json.py" "$out/bench.json"

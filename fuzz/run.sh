#!/usr/bin/env bash
# Run every fuzz target for FUZZ_SECONDS (default 600) each, one core, from the seed
# corpus of the repository's own broken and good inputs:  bash fuzz/run.sh
# Needs the nightly toolchain and cargo-fuzz (cargo install cargo-fuzz).
set -euo pipefail
cd "$(dirname "$0")"
secs=${FUZZ_SECONDS:-600}
mkdir -p corpus/csv_table corpus/rig_file corpus/model_file
cp ../tests/bad_inputs/*.csv corpus/csv_table/
head -c 3000 ../fixtures/models/si_pos_noisy.csv > corpus/csv_table/si_head.csv
head -c 3000 ../fixtures/emps/emps_estimation.csv > corpus/csv_table/emps_head.csv
cp ../tests/bad_inputs/*.toml ../fixtures/models/si_rig.toml ../fixtures/emps/emps_rig.toml corpus/rig_file/
cp ../tests/bad_models/*.toml ../fixtures/models/*.toml corpus/model_file/
for t in csv_table rig_file model_file; do
  cargo +nightly fuzz run -O "$t" "corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 2>&1 | tail -n 12 > "fuzz_$t.log" || true
  echo "$t: $(grep -E 'Done|SUMMARY|crash|panicked' "fuzz_$t.log" | tail -n 3)"
done

#!/usr/bin/env bash
# Regenerate the committed reports: bash reports/make.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/frictionid
f=fixtures/models
"$bin" identify $f/si_pos_noisy.csv $f/si_neg_noisy.csv --rig $f/si_rig.toml --out reports/si
"$bin" identify $f/effect_pivot_friction_noisy.csv --rig $f/si_rig.toml --out reports/effect_pivot_friction
"$bin" simulate --preset paper --out reports/paper/run.csv
"$bin" identify fixtures/emps/emps_estimation.csv --rig fixtures/emps/emps_rig.toml --out reports/emps
"$bin" validate reports/si/model.toml $f/effect_pivot_friction_noisy.csv --rig $f/si_rig.toml --out reports/validate_pivot
cargo run --release --quiet --example slider_runs -- --data ../shared/data/stickslip --out reports/slider > /dev/null

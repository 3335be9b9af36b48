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
# Force pulses added after the controller's saturation: the closed loop with the rig
# file's added channel, and without it.
"$bin" validate fixtures/emps/pulses_model.toml fixtures/emps/emps_pulses.csv --rig fixtures/emps/emps_pulses_rig.toml --out reports/emps_pulses
"$bin" validate fixtures/emps/pulses_model.toml fixtures/emps/emps_pulses.csv --rig fixtures/emps/emps_rig.toml --out reports/emps_pulses_without_added
"$bin" sweep $f/si_damped.toml --vary v_b=0.05:1.0:60 --out reports/sweep_si_damped
"$bin" sweep $f/si_damped.toml --vary v_b=0.1:1.0:19 --vary c2=2:14:13 --out reports/sweep_si_damped_c2
"$bin" validate reports/si/model.toml $f/effect_pivot_friction_noisy.csv --rig $f/si_rig.toml --out reports/validate_pivot
cargo run --release --quiet --example slider_runs -- --data ../shared/data/stickslip --out reports/slider > /dev/null
"$bin" sweep reports/slider/k168_v1100/model.toml --vary V=2e-5:5e-3:25 --vary k=100:3000:15 --out reports/slider/sweep_k168_v1100

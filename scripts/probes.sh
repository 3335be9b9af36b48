#!/usr/bin/env bash
# Probes of the command line as a careless or hostile user would run it: each names what
# it tries, the exit code it must get, a phrase the error must hold, and what must be
# left on disk. Prints one line a probe and the count that held.
#   cargo build --release && bash scripts/probes.sh
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="$PWD/target/release/frictionid"
FIX="$PWD/fixtures/models"
BAD="$PWD/tests/bad_inputs"
W=$(mktemp -d /tmp/frictionid-probes.XXXXXX)
trap 'rm -rf "$W"' EXIT
held=0
failed=0

# probe NAME CODE PHRASE -- COMMAND...: the exit code must be CODE and stderr hold PHRASE.
probe() {
    local name=$1 code=$2 phrase=$3
    shift 4
    local err rc
    err=$("$@" 2>&1 >/dev/null)
    rc=$?
    if [[ $rc == "$code" && ( -z $phrase || $err == *"$phrase"* ) ]]; then
        held=$((held + 1))
        echo "held   $name"
    else
        failed=$((failed + 1))
        echo "FAILED $name: exit $rc (want $code); ${err:0:300}"
    fi
}

# check NAME CONDITION...: a condition on what is left behind.
check() {
    local name=$1
    shift
    if "$@"; then
        held=$((held + 1))
        echo "held   $name"
    else
        failed=$((failed + 1))
        echo "FAILED $name"
    fi
}

rig_with() { sed "s/$1/$2/" "$FIX/si_rig.toml" >"$W/$3"; }
id() { "$BIN" identify "$@"; }
REC="$FIX/si_pos_noisy.csv"
RIG="$FIX/si_rig.toml"

# Outputs that are not regular files.
mkfifo "$W/fifo"
probe "simulate --out a FIFO" 2 "not a regular file" -- "$BIN" simulate "$FIX/si_pos.toml" --out "$W/fifo" --no-plot
check "the FIFO is still a FIFO" test -p "$W/fifo"
probe "simulate --plot a FIFO" 2 "not a regular file" -- "$BIN" simulate "$FIX/si_pos.toml" --out "$W/run.csv" --plot "$W/fifo"
check "no run.csv beside the refused plot" test ! -e "$W/run.csv"
probe "simulate --out /dev/full" 2 "not a regular file" -- "$BIN" simulate "$FIX/si_pos.toml" --out /dev/full --no-plot
check "/dev/full is still a device" test -c /dev/full
ln -s "$W/elsewhere.csv" "$W/link.csv"
probe "simulate --out a symbolic link" 2 "symbolic link" -- "$BIN" simulate "$FIX/si_pos.toml" --out "$W/link.csv" --no-plot
touch "$W/afile"
probe "identify --out a file" 2 "" -- id "$REC" --rig "$RIG" --out "$W/afile" --no-diagnose
probe "identify --out under a file" 1 "afile" -- id "$REC" --rig "$RIG" --out "$W/afile/report" --no-diagnose
mkdir -p "$W/user" && echo notes >"$W/user/notes.txt"
probe "identify --out a folder with a user's file" 2 "notes.txt" -- id "$REC" --rig "$RIG" --out "$W/user" --no-diagnose
check "the user's file is untouched" grep -q notes "$W/user/notes.txt"

# Inputs given twice, outputs colliding with inputs.
probe "the same recording twice" 2 "same file" -- id "$REC" "$REC" --rig "$RIG" --out "$W/r2"
probe "the same recording by ./ alias" 2 "same file" -- id "$REC" "$FIX/./si_pos_noisy.csv" --rig "$RIG" --out "$W/r2"
ln -s "$REC" "$W/alias.csv"
probe "the same recording by a symbolic link" 2 "same file" -- id "$REC" "$W/alias.csv" --rig "$RIG" --out "$W/r2"
mkdir -p "$W/same" && cp "$REC" "$W/same/run.csv" && cp "$REC" "$W/same/run.tsv"
probe "two recordings sharing a stem" 2 "run" -- id "$W/same/run.csv" "$W/same/run.tsv" --rig "$RIG" --out "$W/r3"
mkdir -p "$W/here" && cp "$REC" "$W/here/a.csv" && echo png >"$W/here/a_time.png"
probe "--out . beside the recordings" 2 "" -- id "$W/here/a.csv" --rig "$RIG" --out "$W/here"
check "the input a_time.png is untouched" grep -q png "$W/here/a_time.png"
check "no report left beside the inputs" test ! -e "$W/here/model.toml" -a ! -e "$W/r2" -a ! -e "$W/r3"

# Rigs the sampling cannot resolve, models that cannot run.
rig_with "k1 = 300.0" "k1 = 1e12" stiff.toml
probe "a rig with k1 = 1e12" 1 "fastest mode" -- id "$REC" --rig "$W/stiff.toml" --out "$W/r4"
rig_with "m = 0.6" "m = 1e-12" light.toml
probe "a rig with m = 1e-12" 1 "fastest mode" -- id "$REC" --rig "$W/light.toml" --out "$W/r4"
rig_with "c1 = 0.0" "c1 = 1e300" damped.toml
probe "a rig with c1 = 1e300" 1 "validation run(s) failed" -- id "$REC" --rig "$W/damped.toml" --out "$W/r4" --no-diagnose
check "no report of a refused rig" test ! -e "$W/r4"
sed "s/k1 = 300.0/k1 = 1e300/" "$FIX/si_pos.toml" >"$W/stiff_model.toml"
probe "simulate a model that stops" 1 "stiff_model.toml: simulation stopped" -- "$BIN" simulate "$W/stiff_model.toml" --out "$W/s.csv" --no-plot
check "no output of a stopped simulation" test ! -e "$W/s.csv"
probe "identify past its work budget" 1 "budget of" -- id "$FIX/effect_fade_noisy.csv" --rig "$RIG" --out "$W/r5" --budget 20
probe "a negative work budget" 2 "positive" -- id "$REC" --rig "$RIG" --out "$W/r5" --budget=-1
probe "simulate past the address-space limit" 2 "address-space limit" -- bash -c "ulimit -v 4000000; exec '$BIN' simulate --preset paper --duration 2e4 --rate 1000 --no-plot --out '$W/big.csv'"
check "no output of a refused simulation" test ! -e "$W/big.csv"

# Broken recordings and rig files (each must name the file).
for f in empty header_only missing_column not_a_number ragged_row time_decreasing nan_value inf_value too_short no_stick not_utf8 duplicate_column; do
    probe "broken recording $f.csv" 1 "$f.csv" -- id "$BAD/$f.csv" --rig "$BAD/rig.toml" --out "$W/r6"
done
for f in rig_typo rig_missing_k3 rig_wrong_kind rig_zero_scale rig_bad_method; do
    probe "broken rig file $f.toml" 1 "$f.toml" -- id "$BAD/good.csv" --rig "$BAD/$f.toml" --out "$W/r6"
done
check "no report of a broken input" test ! -e "$W/r6"
python3 - "$REC" "$W/huge.csv" <<'EOF'
import sys
lines = open(sys.argv[1]).read().splitlines()
f = lines[5].split(",")
f[1] = "9" * 10_000_000
lines[5] = ",".join(f)
open(sys.argv[2], "w").write("\n".join(lines) + "\n")
EOF
err=$(id "$W/huge.csv" --rig "$RIG" --out "$W/r7" 2>&1 >/dev/null)
check "a 10 MB field is quoted in short" test "${#err}" -lt 1000

# A rig file that is a FIFO is read once.
mkfifo "$W/rig_fifo.toml"
(cat "$RIG" >"$W/rig_fifo.toml") &
probe "a rig file that is a FIFO" 0 "" -- timeout 60 "$BIN" identify "$REC" --rig "$W/rig_fifo.toml" --out "$W/r8" --no-diagnose
check "its report is whole" test -s "$W/r8/model.toml" -a -s "$W/r8/summary.json"

# A run killed mid-way leaves the previous report whole and no staging folder.
id "$REC" --rig "$RIG" --out "$W/keep" --no-diagnose >/dev/null 2>&1
before=$(cat "$W/keep"/* | md5sum)
for delay in 0.2 0.6 1.5; do
    "$BIN" identify "$FIX/effect_fade_noisy.csv" --rig "$RIG" --out "$W/keep" >/dev/null 2>&1 &
    pid=$!
    sleep "$delay"
    kill -9 "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
    check "a kill after $delay s leaves the previous report" test "$(cat "$W/keep"/* | md5sum)" == "$before"
    check "its staging folder waits for the next run" test -n "$(ls -A "$W" | grep '^\.keep\.')"
done
id "$REC" --rig "$RIG" --out "$W/keep" --no-diagnose >/dev/null 2>&1
check "the next run removes the killed runs' staging folders" test -z "$(ls -A "$W" | grep '^\.keep\.')"

echo "$held held, $failed failed"
[[ $failed == 0 ]]

#!/bin/sh
# Time HPIPM (d_ocp_qp_ipm_solve, cold start) on the masses at N = 6, 12, 24
# and the AR.Drone axis model: one JSON line per (problem, mode) on stdout;
# residual diagnostics go to $PEERS/out/diag.jsonl (checks to check.jsonl
# with CHECK=1). Run from the repository root, by hand (see README.md here).
#   PEERS=DIR        holds the blasfeo and hpipm checkouts; libraries, data and output go there too
#   SECONDS_PER=1.5  timed seconds per (problem, mode)
#   MODES="SPEED_ABS SPEED BALANCE"
#   X0=elim|box      x0 eliminated (stage 0 input-only, default) or fixed by an equality box
#   CHECK=1          also verify each solution against `fastmpc-codegen export-qp`
set -eu
PEERS=${PEERS:?set PEERS to the folder holding the blasfeo and hpipm checkouts}
HERE=$(dirname "$0")
CODEGEN=target/release/fastmpc-codegen
SECONDS_PER=${SECONDS_PER:-1.5}
MODES=${MODES:-"SPEED_ABS SPEED BALANCE"}
X0=${X0:-elim}
CHECK=${CHECK:-0}
I=$PEERS/install
[ -f "$I/hpipm/lib/libhpipm.a" ] && [ -f "$I/blasfeo/lib/libblasfeo.a" ] || PEERS=$PEERS sh "$HERE/build_libs.sh" >"$PEERS/build_libs.log" 2>&1
[ -x $CODEGEN ] || cargo build --release -p fastmpc-codegen
mkdir -p "$PEERS/specs" "$PEERS/data" "$PEERS/out"
gcc -O2 -std=c99 -I"$I/hpipm/include" -I"$I/blasfeo/include" "$HERE/hpipm_masses.c" -o "$PEERS/hpipm_masses" \
    "$I/hpipm/lib/libhpipm.a" "$I/blasfeo/lib/libblasfeo.a" -lm
python3 "$HERE/masses_spec.py" "$PEERS/specs" 6 12 24
: >"$PEERS/out/diag.jsonl"
[ "$CHECK" = 1 ] && : >"$PEERS/out/check.jsonl"
for spec in "$PEERS/specs/masses6.toml" "$PEERS/specs/masses12.toml" "$PEERS/specs/masses24.toml" generated/models/ardrone_axis.toml; do
    name=$(basename "$spec" .toml)
    python3 "$HERE/mkdata.py" "$spec" "$PEERS/data/$name.dat" $CODEGEN 2>>"$PEERS/out/diag.jsonl" || true
    for mode in $MODES; do
        "$PEERS/hpipm_masses" "$PEERS/data/$name.dat" "$mode" "$SECONDS_PER" --x0 "$X0" --dump "$PEERS/out/sol_${name}_$mode.json" 2>>"$PEERS/out/diag.jsonl" || true
        [ "$CHECK" = 1 ] && python3 "$HERE/check.py" "$spec" "$PEERS/out/sol_${name}_$mode.json" $CODEGEN >>"$PEERS/out/check.jsonl"
    done
done
exit 0

#!/bin/sh
# Regenerates the clipper study's figures and tables in docs/figures/ (docs/clipper.md shows
# them). Usage: scripts/figures.sh [path/to/bondsim]
set -e
BONDSIM=${1:-./target/release/bondsim}
OUT=docs/figures
mkdir -p "$OUT/ch5" "$OUT/setup" "$OUT/setup-modified" "$OUT/philips" "$OUT/oned"
for sweep in sweep_frequency sweep_resonance sweep_mu_x sweep_mu_y sweep_Tc; do
  "$BONDSIM" run models/clipper/ch5.json --analysis $sweep --out "$OUT/ch5" > "$OUT/ch5/$sweep.txt"
done
"$BONDSIM" run models/clipper/ch5.json --analysis at_f --out "$OUT/ch5" > "$OUT/ch5/at_f.txt"
for m in setup setup-modified; do
  "$BONDSIM" run models/clipper/$m.json --analysis sweep_frequency --out "$OUT/$m" > "$OUT/$m/sweep_frequency.txt"
  "$BONDSIM" run models/clipper/$m.json --analysis at_f > "$OUT/$m/at_f.txt"
done
"$BONDSIM" run models/clipper/philips.json --analysis at_f > "$OUT/philips/at_f.txt"
for v in springs no_springs; do
  "$BONDSIM" run models/clipper/oned.json --analysis staircase --variant $v --out "$OUT/oned/$v" > "$OUT/oned/staircase-$v.txt"
done
# The drawings of docs/analogies.md: four views of a mass-spring-damper and the clipper, three
# of the Duffing oscillator (a user-defined spring),
# the circuit of the RLC, and the chain's spring-and-damper pairs.
mkdir -p "$OUT/draw"
for m in msd clipper duffing; do
  for v in circuit mechanical bondgraph; do
    "$BONDSIM" draw models/$m.json --view $v --svg "$OUT/draw/$m-$v.svg" 2>/dev/null
  done
done
for m in msd clipper; do
  "$BONDSIM" draw models/$m.json --view impedance --svg "$OUT/draw/$m-impedance.svg" 2>/dev/null
done
"$BONDSIM" draw models/rlc.json --view circuit --svg "$OUT/draw/rlc-circuit.svg" 2>/dev/null
"$BONDSIM" draw models/lever.json --view bondgraph --svg "$OUT/draw/lever-bondgraph.svg" 2>/dev/null
"$BONDSIM" generate chain --n 3 --out "$OUT/draw/chain-3.json"
"$BONDSIM" draw "$OUT/draw/chain-3.json" --view mechanical --svg "$OUT/draw/chain-3-mechanical.svg" 2>/dev/null
"$BONDSIM" draw "$OUT/draw/chain-3.json" --view bondgraph --svg "$OUT/draw/chain-3-bondgraph.svg" 2>/dev/null
"$BONDSIM" response models/rlc.json --input source --output C1.v --from 10 --to 1000 --svg "$OUT/draw/rlc-bode.svg" \
  --nyquist "$OUT/draw/rlc-nyquist.svg" --step "$OUT/draw/rlc-step.svg" > /dev/null
"$BONDSIM" run models/clipper/ch5.json --analysis steady --audit --out "$OUT/draw/audit" > "$OUT/draw/audit.txt" 2>/dev/null
# The clipper lesson of docs/analogies.md (section 8): its Bode plot with and without springs,
# and its modes about the start point.
"$BONDSIM" response models/clipper/ch5.json --input supply --output cutter.v --variant base --variant no_springs \
  --from 1 --to 10000 --svg "$OUT/draw/clipper-bode.svg" > /dev/null 2>&1
"$BONDSIM" draw models/clipper/ch5.json --view impedance --svg "$OUT/draw/ch5-impedance.svg" 2>/dev/null
"$BONDSIM" modes models/clipper/ch5.json > "$OUT/draw/clipper-modes.txt" 2>/dev/null
"$BONDSIM" modes models/clipper/ch5.json --variant no_springs > "$OUT/draw/clipper-modes-no-springs.txt" 2>/dev/null
echo "figures written to $OUT"

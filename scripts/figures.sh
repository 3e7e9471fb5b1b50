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
echo "figures written to $OUT"

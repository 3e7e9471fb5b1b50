#!/bin/sh
# Per-stage times, solve time and peak memory of the generated chain and ladder at each size.
# Prints one markdown table. (ngspice at equal accuracy: scripts/vs_ngspice.py.)
# Usage: scripts/scaling.sh [sizes...]   (default: 100 1000 10000 100000)
set -e
BONDSIM=${BONDSIM:-./target/release/bondsim}
SIZES=${*:-100 1000 10000 100000}
DIR=$(mktemp -d)
printf '| model | N | unknowns | read | validate | network | equations | structure | tapes+setup | integrate | steps | peak RSS |\n'
printf '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n'
for kind in chain ladder; do
  for n in $SIZES; do
    f="$DIR/$kind$n.json"
    "$BONDSIM" generate $kind --n $n --out "$f"
    /usr/bin/time -v "$BONDSIM" run "$f" --timings --json > "$DIR/out.json" 2> "$DIR/err.txt" || true
    awk -v kind=$kind -v n=$n -v rss="$(grep 'Maximum resident' "$DIR/err.txt" | awk '{print $6}')" \
        -v steps="$(python3 -c "import json;print(json.load(open('$DIR/out.json'))['stats']['steps'])" 2>/dev/null)" '
      /ms  read/ {r=$1} /ms  validate/ {v=$1} /ms  network/ {w=$1} /ms  equations/ {e=$1}
      /ms  structure/ {s=$1} /ms  tapes/ {t=$1} /ms  integrate/ {i=$1}
      /unknowns after reduction/ {u=$1; gsub(/\(/, "", u)}
      END { printf "| %s | %s | %s | %s ms | %s ms | %s ms | %s ms | %s ms | %s ms | %s ms | %s | %.0f MB |\n", kind, n, u, r, v, w, e, s, t, i, steps, rss/1024 }' "$DIR/err.txt"
  done
done
rm -rf "$DIR"

#!/bin/sh
# Per-stage times, solve time and peak memory of the generated chain and ladder at each size,
# and ngspice on the same ladder when it is installed. Prints one markdown table.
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
if command -v ngspice > /dev/null 2>&1; then
  printf '\n| ngspice, same ladder | N | wall time |\n| --- | --- | --- |\n'
  for n in $SIZES; do
    [ "$n" -gt 10000 ] && continue
    net="$DIR/ladder$n.cir"
    {
      echo "RLC ladder of $n sections"
      echo "V1 in 0 SIN(0 1 50)"
      i=1; prev=in
      while [ $i -le $n ]; do
        echo "R$i $prev r$i 0.05"; echo "L$i r$i n$i 1m"; echo "C$i n$i 0 1m"; prev=n$i; i=$((i+1))
      done
      echo ".tran 1m 0.2"
      echo ".end"
    } > "$net"
    s=$(date +%s%N); ngspice -b "$net" > /dev/null 2>&1 || true; e=$(( ($(date +%s%N) - s) / 1000000 ))
    printf '| ngspice | %s | %s ms |\n' $n $e
  done
fi
rm -rf "$DIR"

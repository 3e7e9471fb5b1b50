#!/bin/sh
# Per-stage times, solve time and peak memory of the generated chain and ladder at each size.
# Prints one markdown table. Each stage's time is the minimum over RUNS runs (default 3; one run
# at 10^5 and above unless RUNS is set): single runs on a shared VM vary by 3x, mostly from
# first-touch memory. (ngspice at equal accuracy: scripts/vs_ngspice.py.)
# Usage: [RUNS=n] scripts/scaling.sh [sizes...]   (default: 100 1000 10000 100000)
set -e
BONDSIM=${BONDSIM:-./target/release/bondsim}
SIZES=${*:-100 1000 10000 100000}
DIR=$(mktemp -d)
printf '| model | N | unknowns | read | validate | network | equations | structure | tapes+setup | integrate | steps | peak RSS | runs |\n'
printf '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n'
for kind in chain ladder; do
  for n in $SIZES; do
    f="$DIR/$kind$n.json"
    "$BONDSIM" generate $kind --n $n --out "$f"
    runs=${RUNS:-3}
    [ -z "$RUNS" ] && [ "$n" -ge 100000 ] && runs=1
    : > "$DIR/all.txt"
    i=0
    while [ $i -lt $runs ]; do
      /usr/bin/time -v "$BONDSIM" run "$f" --timings --json > "$DIR/out.json" 2> "$DIR/err.txt" || true
      cat "$DIR/err.txt" >> "$DIR/all.txt"
      i=$((i+1))
    done
    steps=$(python3 -c "import json;print(json.load(open('$DIR/out.json'))['stats']['steps'])" 2>/dev/null)
    awk -v kind=$kind -v n=$n -v steps="$steps" -v runs=$runs '
      function keep(name, v) { if (!(name in m) || v < m[name]) m[name] = v }
      /ms  read/ {keep("r", $1)} /ms  validate/ {keep("v", $1)} /ms  network/ {keep("w", $1)}
      /ms  equations/ {keep("e", $1)} /ms  structure/ {keep("s", $1)} /ms  tapes/ {keep("t", $1)}
      /ms  integrate/ {keep("i", $1)}
      /unknowns after reduction/ {u=$1; gsub(/\(/, "", u)}
      /Maximum resident/ {if ($6 > rss) rss = $6}
      END { printf "| %s | %s | %s | %s ms | %s ms | %s ms | %s ms | %s ms | %s ms | %s ms | %s | %.0f MB | %s |\n", kind, n, u, m["r"], m["v"], m["w"], m["e"], m["s"], m["t"], m["i"], steps, rss/1024, runs }' "$DIR/all.txt"
  done
done
rm -rf "$DIR"

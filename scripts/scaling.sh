#!/bin/sh
# Per-stage times, solve time and peak memory of the generated chain and ladder at each size.
# Prints one markdown table. On a shared VM single runs vary by up to 3x (mostly first-touch
# memory), so each figure is a minimum:
# - the compile stages (read ... tapes+setup) over COMPILE_RUNS runs (default 5) of the model
#   stopped after its first output step: they do not depend on the simulated time, and short
#   runs make enough repeats affordable at 10^5. Below 10^5 four times as many: a burst of load
#   on the host can last through a few runs of 50 ms, and an inflated small-N minimum would
#   flatter the growth ratios below;
# - integration, steps and peak RSS over RUNS full runs (default 3; one at 10^5 and above
#   unless RUNS is set).
# Then, per model, each stage's growth over two decades of N against N log N.
# (ngspice at equal accuracy: scripts/vs_ngspice.py.)
# Usage: [RUNS=n] [COMPILE_RUNS=n] scripts/scaling.sh [sizes...]   (default: 100 1000 10000 100000)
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
    sed 's/"stop":"[^"]*","step":"[^"]*"/"stop":"1 us","step":"1 us"/' "$f" > "$DIR/short.json"
    runs=${RUNS:-3}
    [ -z "$RUNS" ] && [ "$n" -ge 100000 ] && runs=1
    compile_runs=${COMPILE_RUNS:-5}
    [ "$n" -lt 100000 ] && compile_runs=$((compile_runs * 4))
    : > "$DIR/short.txt"
    : > "$DIR/full.txt"
    i=0
    while [ $i -lt $compile_runs ]; do
      "$BONDSIM" run "$DIR/short.json" --timings > /dev/null 2>> "$DIR/short.txt" || true
      i=$((i+1))
    done
    i=0
    while [ $i -lt $runs ]; do
      /usr/bin/time -v "$BONDSIM" run "$f" --timings --json > "$DIR/out.json" 2> "$DIR/err.txt" || true
      cat "$DIR/err.txt" >> "$DIR/full.txt"
      i=$((i+1))
    done
    steps=$(python3 -c "import json;print(json.load(open('$DIR/out.json'))['stats']['steps'])" 2>/dev/null)
    awk -v kind=$kind -v n=$n -v steps="$steps" -v runs="$compile_runs/$runs" '
      function keep(name, v) { if (!(name in m) || v < m[name]) m[name] = v }
      FNR == 1 { file++ }
      file == 1 && /ms  read/ {keep("r", $1)} file == 1 && /ms  validate/ {keep("v", $1)}
      file == 1 && /ms  network/ {keep("w", $1)} file == 1 && /ms  equations/ {keep("e", $1)}
      file == 1 && /ms  structure/ {keep("s", $1)} file == 1 && /ms  tapes/ {keep("t", $1)}
      file == 2 && /ms  integrate/ {keep("i", $1)}
      file == 2 && /unknowns after reduction/ {u=$1; gsub(/\(/, "", u)}
      file == 2 && /Maximum resident/ {if ($6 > rss) rss = $6}
      END { printf "| %s | %s | %s | %s ms | %s ms | %s ms | %s ms | %s ms | %s ms | %s ms | %s | %.0f MB | %s |\n", kind, n, u, m["r"], m["v"], m["w"], m["e"], m["s"], m["t"], m["i"], steps, rss/1024, runs }' "$DIR/short.txt" "$DIR/full.txt" | tee -a "$DIR/rows.md"
  done
done
# The scaling target: no stage may grow faster than N log N over two decades (10^3 to
# 10^5), i.e. by more than (100 N log 100N) / (N log N); printed for every N whose 100 N ran.
awk -F'|' '
  { gsub(/ /, "", $2); gsub(/ /, "", $3); kind = $2; n = $3 + 0
    if (!(kind in seen)) { seen[kind] = 1; kinds[++nk] = kind }
    sizes[kind, ++ns[kind]] = n
    for (c = 5; c <= 11; c++) { v = $c; gsub(/[ a-z]/, "", v); t[kind, n, c] = v + 0 } }
  END {
    split("read validate network equations structure tapes+setup integrate", name, " ")
    for (k = 1; k <= nk; k++) {
      kind = kinds[k]
      for (s = 1; s <= ns[kind]; s++) {
        a = sizes[kind, s]; b = 100 * a
        if (a < 2 || !((kind, b, 5) in t)) continue
        bound = (b * log(b)) / (a * log(a))
        line = sprintf("%s, %d -> %d (N log N allows %.0fx):", kind, a, b, bound)
        for (c = 5; c <= 11; c++) {
          r = t[kind, a, c] > 0 ? t[kind, b, c] / t[kind, a, c] : 0
          line = line sprintf(" %s %.0fx%s", name[c - 4], r, r > bound ? " (over)" : "")
        }
        print ""; print line
      }
    }
  }' "$DIR/rows.md"
rm -rf "$DIR"

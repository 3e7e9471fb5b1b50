#!/usr/bin/env bash
# The speed-up of a sharded Monte Carlo study from 1 to 2 workers (docs/scale-out.md, "Measured").
# A copy of a model's Monte Carlo study with SAMPLES samples is run three ways, each worker a
# process on one thread (BONDSIM_THREADS=1): whole, in one process; in 2 parts run one after the
# other (the cost of splitting); and in 2 parts run at once (2 workers), then merged. Prints the
# wall and CPU times and checks that every merged file equals the whole run's.
#
#   scripts/scale_out.sh [MODEL] [STUDY] [SAMPLES]
#   scripts/scale_out.sh models/msd-tolerance.json spread 10000
set -euo pipefail
cd "$(dirname "$0")/.."
MODEL=${1:-models/msd-tolerance.json}
STUDY=${2:-spread}
SAMPLES=${3:-10000}
B=${BONDSIM:-target/release/bondsim}
[ -x "$B" ] || { echo "scale_out.sh: build first (cargo build --release)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The same study with SAMPLES samples, in the model's folder's place (imports resolve alike).
python3 - "$MODEL" "$STUDY" "$SAMPLES" "$work/model.json" <<'PY'
import json, sys
model, study, samples, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
m = json.load(open(model))
[a for a in m["analyses"] if a["name"] == study][0]["samples"] = samples
json.dump(m, open(out, "w"), indent=1)
PY
export BONDSIM_THREADS=1
timed() { # label, command...: prints "label wall_s cpu_s"
  local label=$1; shift
  local t0 t1
  t0=$(date +%s.%N)
  /usr/bin/time -f "%U %S" -o "$work/time" "$@" >/dev/null
  t1=$(date +%s.%N)
  read -r u s < "$work/time"
  printf '%-32s %8.2f s wall %8.2f s CPU\n' "$label" "$(echo "$t1 - $t0" | bc)" "$(echo "$u + $s" | bc)"
}
timed "whole, 1 worker" "$B" run "$work/model.json" --analysis "$STUDY" --out "$work/whole"
timed "2 parts, one after the other" bash -c "'$B' run '$work/model.json' --analysis '$STUDY' --shard 1/2 --out '$work/seq' && '$B' run '$work/model.json' --analysis '$STUDY' --shard 2/2 --out '$work/seq'"
timed "2 parts at once (2 workers)" bash -c "'$B' run '$work/model.json' --analysis '$STUDY' --shard 1/2 --out '$work/par' & '$B' run '$work/model.json' --analysis '$STUDY' --shard 2/2 --out '$work/par'; wait"
timed "merge" "$B" merge "$work/par"
for f in "$work/whole"/*; do
  cmp -s "$f" "$work/par/$(basename "$f")" || { echo "scale_out.sh: $(basename "$f") differs after the merge" >&2; exit 1; }
done
echo "every merged file equals the whole run's ($(ls "$work/whole" | wc -l) files); load average: $(cut -d' ' -f1-3 /proc/loadavg)"

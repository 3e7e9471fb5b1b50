#!/usr/bin/env bash
# Seeds the fuzz corpora (fuzz/corpus/, not committed) from the shipped models and the golden bad
# ones: check_text gets the files, expr every string value in them (after the 8 bytes that place
# the unknowns) and the committed seeds in fuzz/seeds/expr/. compile_model needs no seeds (its
# inputs are generator choices). Idempotent: files are named by their content's hash.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p fuzz/corpus/check_text fuzz/corpus/expr fuzz/corpus/compile_model
for f in models/*.json models/*/*.json tests/bad/*.json tests/bad/definitions/*.json; do
  cp "$f" "fuzz/corpus/check_text/$(sha1sum < "$f" | cut -c1-16)"
done
cp fuzz/seeds/expr/* fuzz/corpus/expr/
if command -v jq >/dev/null 2>&1; then
  # A file jq cannot read is skipped.
  for f in models/*.json models/*/*.json; do
    jq -r '.. | strings' "$f" 2>/dev/null || true
  done | sort -u | while IFS= read -r v; do
    out="fuzz/corpus/expr/$(printf '%s' "$v" | sha1sum | cut -c1-16)"
    { printf '\x10\x28\xe0\x05\x31\xc8\x19\x7f'; printf '%s' "$v"; } > "$out"
  done
else
  echo "seed.sh: jq not found: expr is seeded from fuzz/seeds/expr only" >&2
fi
echo "seeded: $(ls fuzz/corpus/check_text | wc -l) check_text, $(ls fuzz/corpus/expr | wc -l) expr inputs"

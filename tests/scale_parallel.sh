#!/bin/sh
# The README's GNU parallel recipe (issue 20), run on a small synthetic cohort: a template, one
# correspondence process per subject, Gram shards, the merge; checked against the all-at-once
# correspondence (bytes) and the single-process model (ssm model --reference, 1e-9 by the
# models' own comparison in tests/test_scale.c; here: the same mode count and a clean exit).
# Skips (exit 0, saying so) when GNU parallel is not installed. Usage: tests/scale_parallel.sh
# [SSM]   (default $SSM, else build/ssm). About 20 s on 2 shared cores.
set -eu
if ! command -v parallel >/dev/null 2>&1 || ! parallel --version 2>/dev/null | grep -q 'GNU parallel'; then
  echo "scale_parallel: skipped: GNU parallel is not installed (Debian: apt-get install parallel)"
  exit 0
fi
SSM=$(cd "$(dirname "${1:-${SSM:-build/ssm}}")" && pwd)/$(basename "${1:-${SSM:-build/ssm}}")
[ -x "$SSM" ] || { echo "scale_parallel: no ssm tool at $SSM" >&2; exit 1; }
W=$(mktemp -d /tmp/shapekit_parallel.XXXXXX)
trap 'rm -rf "$W"' EXIT
cd "$W"
t0=$(date +%s)
"$SSM" synth --kind bean --count 3 --seed 21 --spacing 2 --quiet --out pop
# --- the recipe (README, "Cohorts") ---
"$SSM" template --method naive --quiet --out T pop/*.nii.gz > /dev/null
parallel --will-cite --halt never --joblog corr.log \
  "$SSM" correspond --method naive --template T --quiet --out 'corr/{= s:.*/::; s:\..*:: =}' {} ::: pop/*.nii.gz
ls corr/*/*.vtk > shapes.txt
REF=$(head -n 1 shapes.txt)
P=3
mkdir -p shards
seq 0 $((P - 1)) | parallel --will-cite --halt never --joblog gram.log \
  "$SSM" gram --reference "$REF" --list shapes.txt --block {}/$P --quiet --out shards/{}.shard > /dev/null
"$SSM" model --merge --quiet --out model.ssm shards/*.shard > merged.json
# --- checks ---
fails=$(awk 'FNR > 1 && $7 != 0' corr.log gram.log | wc -l)
[ "$fails" -eq 0 ] || { echo "scale_parallel: $fails jobs failed:"; cat corr.log gram.log; exit 1; }
"$SSM" correspond --method naive --quiet --out all pop/*.nii.gz
for f in pop/*.nii.gz; do
  n=$(basename "$f" .nii.gz)
  cmp -s "all/$n.vtk" "corr/$n/$n.vtk" || { echo "scale_parallel: corr/$n/$n.vtk differs from the all-at-once run's"; exit 1; }
done
"$SSM" model --reference "$REF" --list shapes.txt --quiet --out single.ssm > single.json
m1=$(sed 's/.*"modes": \([0-9]*\).*/\1/' merged.json); m2=$(sed 's/.*"modes": \([0-9]*\).*/\1/' single.json)
[ "$m1" = "$m2" ] || { echo "scale_parallel: merged model has $m1 modes, single-process $m2"; exit 1; }
echo "scale_parallel: ok: 3 subjects, $P shards through GNU parallel $(parallel --version | head -n 1 | awk '{print $3}'), outputs equal the all-at-once run's, $(( $(date +%s) - t0 )) s"

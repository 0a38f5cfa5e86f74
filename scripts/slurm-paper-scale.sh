#!/bin/bash
# The paper's scale on a Slurm cluster: SCENE with SAMPLES samples as SHARDS array tasks,
# then one dependent job that merges them into OUT/results.json (bitwise equal to a single
# run of all samples: sample i draws from the stream (seed, i), merged along a fixed tree).
#
#   scripts/slurm-paper-scale.sh                 # paper-fig1, 800,000 samples, 100 shards
#   SCENE=my-scene.json SAMPLES=24000 SHARDS=10 OUT=runs/mine scripts/slurm-paper-scale.sh
#
# Expected time per shard (paper-fig1, 8000 samples: a 4000-sweep Metropolis start, then
# 1667 leapfrog steps with the path-integral observables): 120 s wall on 2 cores, 237 CPU-s
# (measured with `noneq run paper-fig1 --samples 800000 --shard 0/100`, VERIFICATION.md
# "Speed"); CPU time scales with SAMPLES / SHARDS. The limit below leaves a 5x margin.
# Build first: cargo build --release (the jobs run target/release/noneq).
set -euo pipefail

SCENE=${SCENE:-paper-fig1}
SAMPLES=${SAMPLES:-800000}
SHARDS=${SHARDS:-100}
OUT=${OUT:-runs/${SCENE%.json}-${SAMPLES}}
NONEQ=${NONEQ:-$(pwd)/target/release/noneq}
CPUS=${CPUS:-2}
TIME=${TIME:-00:10:00}

mkdir -p "$OUT/logs"
array=$(sbatch --parsable \
    --job-name="noneq-${SCENE%.json}" \
    --array="0-$((SHARDS - 1))" \
    --cpus-per-task="$CPUS" \
    --time="$TIME" \
    --output="$OUT/logs/shard-%a.log" \
    --wrap="RAYON_NUM_THREADS=$CPUS $NONEQ run $SCENE --samples $SAMPLES --shard \$SLURM_ARRAY_TASK_ID/$SHARDS --quiet --out $OUT")
merge=$(sbatch --parsable \
    --job-name="noneq-merge" \
    --dependency="afterok:$array" \
    --time=00:10:00 \
    --output="$OUT/logs/merge.log" \
    --wrap="$NONEQ merge $OUT --out $OUT")
echo "shards: job $array (array of $SHARDS); merge: job $merge -> $OUT/results.json"

#!/bin/bash
# The paper's scale on a Slurm cluster: SCENE as `noneq reproduce --scale paper` runs it (the
# paper's sample count, canonical starts from the shared Metropolis chains of
# scenes::PAPER_CHAIN, the step, output interval and information stride of
# scenes::paper_scale_of) as SHARDS array tasks, then one dependent job that merges them into
# OUT/results.json (bitwise equal to a single run of all samples: sample i draws from the
# stream (seed, i), merged along a fixed tree).
#
#   scripts/slurm-paper-scale.sh                                   # paper-fig1, 100 shards
#   SCENE=paper-fig2 SHARDS=120 scripts/slurm-paper-scale.sh       # 24,000 samples
#   SCENE=my-scene.json SCALE=default SAMPLES=24000 SHARDS=10 OUT=runs/mine scripts/slurm-paper-scale.sh
#
# Expected time per shard (paper-fig1, 8000 samples: starts from 40 chains, then 500 leapfrog
# steps of dt = 0.01 with the path-integral observables): about 4.5 s wall on 2 cores, twice
# the 2.0-2.4 s of `noneq run paper-fig1 --scale paper --shard 0/200` (VERIFICATION.md
# "Speed", 2026-12-24, last round); CPU time scales with the samples per shard, and
# paper-fig2 costs ~28x more per sample, paper-fig5-t5 ~1.9x. The limit below leaves a wide
# margin.
# Build first: cargo build --release (the jobs run target/release/noneq). The project's
# .cargo/config.toml builds for the CPU it is built on; where the compute nodes are older than
# the node that builds, build for the oldest of them instead, e.g.
# RUSTFLAGS="-C target-cpu=x86-64-v2" cargo build --release (the same results bit for bit,
# scripts/instruction-set-check.sh; only slower).
set -euo pipefail

SCENE=${SCENE:-paper-fig1}
SCALE=${SCALE:-paper}
SAMPLES_ARG=${SAMPLES:+--samples $SAMPLES}
SHARDS=${SHARDS:-100}
OUT=${OUT:-runs/${SCENE%.json}-${SCALE}}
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
    --wrap="RAYON_NUM_THREADS=$CPUS $NONEQ run $SCENE --scale $SCALE $SAMPLES_ARG --shard \$SLURM_ARRAY_TASK_ID/$SHARDS --quiet --out $OUT")
merge=$(sbatch --parsable \
    --job-name="noneq-merge" \
    --dependency="afterok:$array" \
    --time=00:10:00 \
    --output="$OUT/logs/merge.log" \
    --wrap="$NONEQ merge $OUT --out $OUT")
echo "shards: job $array (array of $SHARDS); merge: job $merge -> $OUT/results.json"

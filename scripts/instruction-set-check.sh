#!/bin/bash
# The instruction set changes no bit, and what it is worth: builds noneq twice, as the
# project's .cargo/config.toml does (target-cpu=native, the build host's CPU) and portable
# (baseline x86-64, SSE2), runs one shard of each of the paper's four scenes at the paper's
# scale with both on one thread, ROUNDS interleaved rounds, and prints each run's results
# checksum (the same for both builds, else the script fails) and the median user CPU
# seconds of each build.
#
#   scripts/instruction-set-check.sh            # 3 rounds, about 2 min after the builds
#   ROUNDS=5 scripts/instruction-set-check.sh
set -euo pipefail

ROUNDS=${ROUNDS:-3}
cargo build --release --quiet
RUSTFLAGS="-C target-cpu=x86-64" CARGO_TARGET_DIR=target/portable cargo build --release --quiet
native=target/release/noneq
portable=target/portable/release/noneq
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

checksum() { grep -oE '"checksum": ?"[0-9a-f]+"' "$1"/shard-*.json | grep -oE '[0-9a-f]{16,}'; }

declare -A seconds sums
for round in $(seq 1 "$ROUNDS"); do
    for scene_shard in paper-fig1:0/400 paper-fig2:0/200 paper-fig5-t0:0/400 paper-fig5-t5:0/400; do
        scene=${scene_shard%%:*}
        shard=${scene_shard#*:}
        for build in native portable; do
            bin=${!build}
            rm -rf "$work/out"
            /usr/bin/time -f "%U" -o "$work/time" env RAYON_NUM_THREADS=1 \
                "$bin" run "$scene" --scale paper --shard "$shard" --quiet --out "$work/out" \
                >/dev/null 2>"$work/log" || { cat "$work/log" >&2; exit 1; }
            s=$(tail -1 "$work/time")
            c=$(checksum "$work/out")
            echo "round $round $scene $build: $s s user, checksum ${c:0:16}"
            seconds[$scene.$build]="${seconds[$scene.$build]:-} $s"
            if [ -n "${sums[$scene]:-}" ] && [ "${sums[$scene]}" != "$c" ]; then
                echo "FAIL: $scene: the $build build's results differ from the other build's" >&2
                exit 1
            fi
            sums[$scene]=$c
        done
    done
done

median() { tr ' ' '\n' | grep . | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
echo "same results bit for bit in both builds; median user s (native / portable, ratio):"
for scene in paper-fig1 paper-fig2 paper-fig5-t0 paper-fig5-t5; do
    n=$(echo "${seconds[$scene.native]}" | median)
    p=$(echo "${seconds[$scene.portable]}" | median)
    echo "  $scene: $n / $p = $(awk -v n="$n" -v p="$p" 'BEGIN {printf "%.3f", n / p}')"
done

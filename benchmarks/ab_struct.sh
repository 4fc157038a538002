#!/usr/bin/env bash
# Same-run A/B on a GPU machine of the RK4 rates before (ab_base/pre: a copy of the package at 30bc8e0, the
# scene's scalars as four kernel arguments) and after the SceneArguments struct (this tree), interleaved,
# two rounds, RPY, N = 3, 8, 16, E = 1e3, 1e5, both precisions; records under $OUT.
#   mkdir -p ab_base/pre && git archive 30bc8e0 warp_vortex | tar x -C ab_base/pre
#   (on the device, after .devB/assemble.sh, with ab_base carried) OUT=... bash benchmarks/ab_struct.sh
set -euo pipefail
for round in 1 2; do
  for variant in pre struct; do
    if [ "$variant" = pre ]; then path=/tmp/devwarp:ab_base/pre; else path=/tmp/devwarp:.; fi
    PYTHONPATH=$path python3 -m warp_vortex bench --device cuda:0 --n 3,8,16 --ensembles 1000,100000 \
      --precision float64,float32 --no-numpy --repeats 5 -o "$OUT/ab_struct_${variant}_${round}.json" 2>&1 \
      | grep "RK4" | sed "s/^/$variant$round /" | cut -c1-110
  done
done

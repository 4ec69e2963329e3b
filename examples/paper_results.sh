#!/usr/bin/env bash
# Reproduces the results tables of docs/guides/evaluation.md: every IK method of
# `gplvm-ik evaluate --method` (the scaled GPLVM IK, the paper's method, the
# learned structures bc / gpdm / bgpdm / bc+gpdm / lle / bc+lle, the baselines dls and nn,
# the oracle diagnostic, and auto: the model chosen by cross-validation on the
# training files) on training and held-out hand paths, on the synthetic
# catches (make demo) and on real CMU trials from ../shared.
# Usage: bash examples/paper_results.sh [OUTDIR]   (about 6 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/results}
cmu=../shared/data/cmu
py=.venv/bin/python
# One BLAS thread per run (two runs at a time use both cores): a fit's
# rounding, and with it the trained model, changes with the BLAS thread
# count (bc on the shot: 10.60 degrees on one thread, 12.6 on two), so the
# tables do not depend on how many cores the machine has.
export OPENBLAS_NUM_THREADS=1
methods="auto sgplvm paper dls nn bc gpdm bgpdm bc+gpdm lle bc+lle oracle"
mkdir -p "$out"
$py -m gplvm_ik demo --out "$out/synthetic" > "$out/demo.log" 2>&1
if [ -d "$cmu" ]; then
  for m in $methods; do
    # Two runs at a time: auto's folds on one thread each.
    extra=$([ "$m" = auto ] && echo "--workers 1" || true)
    # Character Creator rig: train on three dribbling trials (400 frames at
    # most), test on part of one of them (a training path) and on two trials
    # the model never saw: the basketball shot and a punch.
    echo "$py -m gplvm_ik evaluate --train $cmu/006_02.bvh $cmu/006_10.bvh $cmu/006_12.bvh \
      --test $cmu/006_02.bvh:0s-4s $cmu/006_14.bvh $cmu/002_05.bvh:0s-6s --max-train-frames 400 --fps 25 \
      --method $m $extra --json $out/cc_$m.json --quiet"
    # The CMU catch-and-throw trial: the first 7.2 s (180 frames at 25 Hz) train, the rest is held out.
    echo "$py -m gplvm_ik evaluate --train $cmu/143_20_30fps.bvh:0s-7.2s \
      --test $cmu/143_20_30fps.bvh:0s-3.6s $cmu/143_20_30fps.bvh:7.2s-10.8s --max-train-frames 400 --fps 25 \
      --method $m $extra --json $out/catch_$m.json --quiet"
  done | xargs -P 2 -I{} bash -c "{} 2> /dev/null"
fi
$py examples/results_table.py "$out"

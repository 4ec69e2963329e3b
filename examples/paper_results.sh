#!/usr/bin/env bash
# Reproduces the results table of README.md: the scaled GPLVM IK (sgplvm)
# against classical IK (dls), on training and held-out hand paths, on the
# synthetic catches (make demo) and on real CMU trials from ../shared.
# Usage: bash examples/paper_results.sh [OUTDIR]   (about 5 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/results}
cmu=../shared/data/cmu
py=.venv/bin/python
mkdir -p "$out"
$py -m gplvm_ik demo --out "$out/synthetic"
if [ -d "$cmu" ]; then
  for m in sgplvm dls; do
    # Character Creator rig: train on three dribbling trials, test on part of
    # one of them (training path) and on the basketball shot (held out).
    $py -m gplvm_ik evaluate --train $cmu/006_02.bvh $cmu/006_10.bvh $cmu/006_12.bvh \
      --test $cmu/006_02.bvh:0-100 $cmu/006_14.bvh $cmu/002_05.bvh:0-150 \
      --method $m --json "$out/cc_$m.json" --quiet
    # The CMU catch-and-throw trial: the first two thirds train, the rest is held out.
    $py -m gplvm_ik evaluate --train $cmu/143_20_30fps.bvh:0-180 \
      --test $cmu/143_20_30fps.bvh:0-90 $cmu/143_20_30fps.bvh:180-270 \
      --method $m --json "$out/catch_$m.json" --quiet
  done
fi
$py - "$out" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
rows = []
m = json.loads((out / "synthetic" / "metrics.json").read_text())
for name in ("train", "test"):
    for method in ("sgplvm", "dls"):
        t = m["results"][name][method]
        rows.append(("synthetic catches", t["file"], method, t))
for stem in ("cc", "catch"):
    for method in ("sgplvm", "dls"):
        p = out / f"{stem}_{method}.json"
        if p.exists():
            for t in json.loads(p.read_text())["tests"]:
                rows.append(("CMU " + ("CC rig" if stem == "cc" else "143_20 catch"), t["file"], method, t))
print("| data | test path | method | hand error mm (mean / max) | pose error deg (mean / max) | latent jump ratio | ms/frame (median) | goals met |")
print("|---|---|---|---|---|---|---|---|")
for data, f, method, t in rows:
    j = "-" if t["latent_jump_ratio"] is None else f"{t['latent_jump_ratio']:.3g}"
    print(f"| {data} | {f} | {method} | {t['hand_err_mm']['mean']:.2g} / {t['hand_err_mm']['max']:.2g} | "
          f"{t['pose_err_deg']['mean']:.3g} / {t['pose_err_deg']['max']:.3g} | {j} | "
          f"{t['ms_per_frame']['median']:.3g} | {t['converged_fraction']:.2f} |")
PY

"""Prints the README's results tables from the JSON files that
examples/paper_results.sh writes: one row per test path and method, and for
each held-out path the share of the gap between the nearest-pose lookup (nn)
and the oracle that each learned method closes."""

import json
import pathlib
import sys

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/results")
METHODS = ["sgplvm", "paper", "bc", "gpdm", "bgpdm", "bc+gpdm", "lle", "bc+lle", "auto", "dls", "nn", "oracle"]
LEARNED = ["sgplvm", "paper", "bc", "gpdm", "bgpdm", "bc+gpdm", "lle", "bc+lle", "auto"]
runs: dict = {}
for stem, data in (("cc", "CMU CC rig"), ("catch", "CMU 143_20 catch")):
    for m in METHODS:
        p = out / f"{stem}_{m}.json"
        if p.exists():
            result = json.loads(p.read_text())
            for t in result["tests"]:
                runs.setdefault((data, t["file"]), {})[m] = t
                if result.get("selection"):  # auto: name what it chose
                    t["chosen"] = result["selection"]["chosen"]["label"]

print("| data | test path | method | hand error mm (max) | pose error deg (mean / max) | pose step error deg (mean) "
      "| latent jump ratio | ms/frame (median / p99 / max) |")
print("|---|---|---|---|---|---|---|---|")
for (data, f), by in runs.items():
    for m in METHODS:
        if m in by:
            t = by[m]
            j = "-" if t["latent_jump_ratio"] is None else f"{t['latent_jump_ratio']:.3g}"
            ms = t["ms_per_frame"]
            name = f"{m} ({t['chosen']})" if "chosen" in t else m
            print(f"| {data} | {f} | {name} | {t['hand_err_mm']['max']:.2g} | {t['pose_err_deg']['mean']:.3g} / "
                  f"{t['pose_err_deg']['max']:.3g} | {t['pose_step_err_deg']['mean']:.3g} | {j} | "
                  f"{ms['median']:.3g} / {ms['p99']:.3g} / {ms['max']:.3g} |")
print()
print("Share of the nn-to-oracle gap in mean pose error closed (1 = as good as the oracle, < 0 = worse than nn):")
print()
print("| data | test path | nn | oracle | " + " | ".join(LEARNED) + " |")
print("|---|---|---|---|" + "---|" * len(LEARNED))
for (data, f), by in runs.items():
    if "nn" not in by or "oracle" not in by or "0-90" in f or "0-100" in f:
        continue
    nn, orc = by["nn"]["pose_err_deg"]["mean"], by["oracle"]["pose_err_deg"]["mean"]
    cells = []
    for m in LEARNED:
        cells.append("-" if m not in by else f"{(nn - by[m]['pose_err_deg']['mean']) / (nn - orc):.2f}")
    print(f"| {data} | {f} | {nn:.3g} | {orc:.3g} | " + " | ".join(cells) + " |")

"""Writes seed inputs for the libFuzzer targets: small valid model,
hierarchical model and skeleton files (and their payloads alone, which the targets also wrap in a
valid container). Usage: python tools/fuzz_corpus.py OUTDIR"""

import pathlib
import sys

import gplvm_ik
from gplvm_ik import datasets


def main(out: str) -> int:
    out = pathlib.Path(out)
    (out / "model").mkdir(parents=True, exist_ok=True)
    (out / "skeleton").mkdir(parents=True, exist_ok=True)
    d = datasets.synthetic_catches(n_trials=2, seed=0)
    Y = d.poses.Y[::6]
    kinds = [{}, {"back_constraints": "rbf", "dynamics": "gpdm"}, {"inducing": 4, "approximation": "fitc"},
             {"topology": "lle", "topology_neighbors": 4}]
    for i, kind in enumerate(kinds):
        m = gplvm_ik.ScaledGPLVM(2, **kind).fit(Y, sequences=[(0, 8), (8, len(Y))], max_iters=5, progress=False)
        path = out / "model" / f"model{i}.gplvm"
        m.save(path)
        raw = path.read_bytes()
        (out / "model" / f"payload{i}").write_bytes(raw[24:-8])  # magic, version, kind, size | payload | checksum
    (out / "hierarchical").mkdir(parents=True, exist_ok=True)
    for i, kind in enumerate([{}, {"inducing": 4, "approximation": "vfe"}]):
        h = gplvm_ik.HierarchicalGPLVM(2, parts={"torso": list(range(0, 7)), "arm": list(range(7, Y.shape[1]))},
                                       **kind).fit(Y, max_iters=5, progress=False)
        path = out / "hierarchical" / f"hier{i}.gplvm"
        h.save(path)
        raw = path.read_bytes()
        (out / "hierarchical" / f"payload{i}").write_bytes(raw[24:-8])
    d.skeleton.save(out / "skeleton" / "catch.skel")
    raw = (out / "skeleton" / "catch.skel").read_bytes()
    (out / "skeleton" / "payload").write_bytes(raw[24:-8])
    s = d.skeleton  # with velocity columns: the optional last record
    gplvm_ik.Skeleton(s.joint_names, s.parents, s.offsets, s.fixed_rotations, s.translated_joints, s.rotated_joints,
                      s.core.effectors, velocity_fps=25.0).save(out / "skeleton" / "velocity.skel")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))

"""Benchmark: forward kinematics and the effector Jacobian.

On the synthetic catch character (17 joints; the hand chain torso ->
clavicle -> shoulder -> elbow -> wrist; D = 27), measured in this run:
  - one right-hand position + its 3 x D Jacobian: ours in C++ (google
    benchmark, no Python), ours from Python (allocation-free call), the same
    math in numpy, and Pinocchio (``pin``, if installed: free-flyer root and
    spherical joints, i.e. the same quaternion parametrisation) from Python;
  - batch FK of every joint over 10,000 poses: ours (one C++ call) vs numpy
    vectorised over the poses.

Usage: python bench/bench_kinematics.py [--cpp-bench PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _timing import compare_times  # noqa: E402

from gplvm_ik import _core, datasets, rotations  # noqa: E402

try:
    import pinocchio as pin
    HAVE_PIN = True
except Exception:  # optional bench extra
    HAVE_PIN = False


def numpy_fk(skel, Y):
    """World positions [T, J, 3] and rotations [T, J, 3, 3], numpy, vectorised over poses."""
    T, J = len(Y), skel.num_joints
    P, R = np.zeros((T, J, 3)), np.zeros((T, J, 3, 3))
    fixed = rotations.to_matrix(skel.fixed_rotations)
    for j, p in enumerate(skel.parents):
        t = np.tile(skel.offsets[j], (T, 1))
        s = skel.core.translation_slot(j)
        if s >= 0:
            t = t + Y[:, s:s + 3]
        s = skel.core.rotation_slot(j)
        local = rotations.to_matrix(Y[:, s:s + 4]) if s >= 0 else np.broadcast_to(fixed[j], (T, 3, 3))
        if p < 0:
            P[:, j], R[:, j] = t, local
        else:
            P[:, j] = P[:, p] + np.einsum("tij,tj->ti", R[:, p], t)
            R[:, j] = R[:, p] @ local
    return P, R


def numpy_tip_and_jacobian(skel, y, chain, joint, offset):
    """Tip position and Jacobian for one pose, numpy, the formulas of the C++ code."""
    P, R = numpy_fk(skel, y[None, :])
    P, R = P[0], R[0]
    tip = P[joint] + R[joint] @ offset
    J = np.zeros((3, len(y)))
    for j in chain:
        p = skel.parents[j]
        Rp = np.eye(3) if p < 0 else R[p]
        s = skel.core.translation_slot(j)
        if s >= 0:
            J[:, s:s + 3] = Rp
        s = skel.core.rotation_slot(j)
        if s >= 0:
            q = y[s:s + 4]
            n = np.linalg.norm(q)
            qh = q / n
            w, u = qh[0], qh[1:]
            v = R[j].T @ (tip - P[j])
            dE = np.zeros((3, 4))
            dE[:, 0] = 2 * w * v + 2 * np.cross(u, v)
            vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
            dE[:, 1:] = -2 * np.outer(v, u) + 2 * np.outer(u, v) + 2 * (u @ v) * np.eye(3) - 2 * w * vx
            J[:, s:s + 4] = Rp @ dE @ ((np.eye(4) - np.outer(qh, qh)) / n)
    return tip, J


def pinocchio_model(skel, chain, offset):
    """The hand chain as a Pinocchio model: free-flyer root, spherical joints."""
    model = pin.Model()
    ids = {}
    fixed = rotations.to_matrix(skel.fixed_rotations)
    for j in chain:
        p = skel.parents[j]
        parent_id = ids.get(p, 0)
        placement = pin.SE3(np.eye(3), skel.offsets[j].copy())
        if p in ids and skel.core.rotation_slot(p) < 0:
            placement = pin.SE3(fixed[p], skel.offsets[j].copy())
        joint = pin.JointModelFreeFlyer() if p < 0 else pin.JointModelSpherical()
        ids[j] = model.addJoint(parent_id, joint, placement, skel.joint_names[j])
    frame = model.addFrame(pin.Frame("tip", ids[chain[-1]], 0, pin.SE3(np.eye(3), offset),
                                     pin.FrameType.OP_FRAME))
    return model, frame


def cpp_bench(path, skeleton_file):
    """Runs the google-benchmark binary; returns {name: ns}."""
    out = subprocess.run([path, "--benchmark_format=json", "--benchmark_filter=Effector|Forward"],
                         env=dict(os.environ, GPLVM_IK_BENCH_SKELETON=str(skeleton_file)),
                         check=True, capture_output=True, text=True).stdout
    return {b["name"]: b["real_time"] for b in json.loads(out)["benchmarks"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpp-bench", default="build/bench/bench/gplvm_ik_bench_cpp")
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "kinematics.json"))
    args = ap.parse_args()

    skel = datasets.catch_skeleton()
    core = skel.core
    e = core.effector_index("right_hand")
    joint_name, offset = skel.effector("right_hand")
    joint = skel.joint_index(joint_name)
    chain = []
    j = joint
    while j >= 0:
        chain.append(j)
        j = skel.parents[j]
    chain = chain[::-1]
    rng = np.random.default_rng(0)
    y = rng.normal(size=skel.feature_dim)

    results = {}
    print(f"kinematics benchmark: {skel.num_joints} joints, hand chain of {len(chain)}, D = {skel.feature_dim}")
    with tempfile.TemporaryDirectory() as tmp:
        skel.save(pathlib.Path(tmp) / "catch.skel")
        if os.access(args.cpp_bench, os.X_OK):
            ns = cpp_bench(args.cpp_bench, pathlib.Path(tmp) / "catch.skel")
            results["cpp_ns"] = ns
            print(f"  ours, C++ (no Python): position + Jacobian {ns['BM_EffectorPositionAndJacobian']:.0f} ns, "
                  f"position {ns['BM_EffectorPosition']:.0f} ns, FK of all joints {ns['BM_ForwardAllJoints']:.0f} ns")
        else:
            print(f"  (C++ benchmark {args.cpp_bench} not built: make bench builds it)")

    ws = _core.SkeletonWorkspace(core)
    J = np.zeros((3, skel.feature_dim), order="F")
    p = np.zeros(3)
    tip_np, J_np = numpy_tip_and_jacobian(skel, y, chain, joint, offset)
    core.effector_jacobian_into(y, e, ws, J, p)
    assert np.allclose(J, J_np, atol=1e-12) and np.allclose(p, tip_np, atol=1e-12)
    fns = {"ours": lambda: core.effector_jacobian_into(y, e, ws, J, p),
           "numpy": lambda: numpy_tip_and_jacobian(skel, y, chain, joint, offset)}
    if HAVE_PIN:
        model, frame = pinocchio_model(skel, chain, offset)
        data = model.createData()
        q = np.concatenate([y[:3], y[4:7], y[3:4]] + [np.r_[y[s + 1:s + 4], y[s]] for s in
                                                      (core.rotation_slot(j) for j in chain[1:])])
        q = np.concatenate([q[:3], q[3:7] / np.linalg.norm(q[3:7])] +
                           [q[k:k + 4] / np.linalg.norm(q[k:k + 4]) for k in range(7, len(q), 4)])
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(data.oMf[frame].translation, p, atol=1e-9), (data.oMf[frame].translation, p)
        fns["pin_jacobian"] = lambda: pin.computeFrameJacobian(model, data, q, frame)
        fns["pin_fk"] = lambda: pin.framesForwardKinematics(model, data, q)
    t = compare_times({k: (lambda f=f: [f() for _ in range(1000)]) for k, f in fns.items()})
    us = {k: v / 1000 * 1e6 for k, v in t.items()}
    results["python_us"] = us
    print(f"  from Python, one call: ours position + Jacobian {us['ours']:.2f} us, numpy {us['numpy']:.1f} us "
          f"({us['numpy'] / us['ours']:.0f}x ours)")
    if HAVE_PIN:
        print(f"  Pinocchio from Python: frame FK {us['pin_fk']:.2f} us, frame Jacobian (with FK) "
              f"{us['pin_jacobian']:.2f} us")
        if "cpp_ns" in results:
            r = results["cpp_ns"]["BM_EffectorPositionAndJacobian"] / 1e3 / us["pin_jacobian"]
            print(f"  ours in C++ / Pinocchio's Jacobian from Python: {r:.2f} "
                  "(Pinocchio's number includes its Python call; ours from Python includes ours)")
        print(f"  ours from Python / Pinocchio from Python: {us['ours'] / us['pin_jacobian']:.2f}")
    else:
        print("  Pinocchio not installed (pip install pin): no comparison")

    Y = rng.normal(size=(10000, skel.feature_dim))
    np.testing.assert_allclose(skel.joint_positions(Y[:5]), numpy_fk(skel, Y[:5])[0], atol=1e-12)
    t = compare_times({"ours": lambda: skel.joint_positions(Y), "numpy": lambda: numpy_fk(skel, Y)})
    results["batch_ms"] = {k: v * 1e3 for k, v in t.items()}
    print(f"  batch FK, all {skel.num_joints} joints x 10,000 poses: ours {t['ours'] * 1e3:.2f} ms, numpy "
          f"{t['numpy'] * 1e3:.2f} ms ({t['numpy'] / t['ours']:.1f}x ours)")
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()

"""``gplvm-ik demo``: the paper's experiment end to end: train, solve a
training and a held-out trajectory, write figures, metrics, motions and a
report."""

from __future__ import annotations

import pathlib

from gplvm_ik import datasets, evaluation, report
from gplvm_ik._extras import require
from gplvm_ik.cli.files import load_spec, parse_spec, write_json
from gplvm_ik.cli.options import gltf_wanted, sparse_kind
from gplvm_ik.evaluation import test_metrics
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.mocap import PoseData, check_same_layout
from gplvm_ik.units import infer_mm_per_unit


def _demo_data(args):
    if args.bvh:
        specs = [parse_spec(s) for s in args.bvh]
        loaded = [load_spec(s) for s in specs]
        if len(loaded) >= 2:
            return (PoseData.concatenate(loaded[:-1]), loaded[-1], specs[-1].label, "real motion capture",
                {"train": None, "test": None})
        data = loaded[0]
        cut = int(0.7 * len(data.Y))
        train = PoseData(Y=data.Y[:cut], skeleton=data.skeleton, fps=data.fps, trials=[(0, cut)],
                         rig=data.rig, sources=data.sources)
        test = PoseData(Y=data.Y[cut:], skeleton=data.skeleton, fps=data.fps, trials=[(0, len(data.Y) - cut)],
                        rig=data.rig, sources=data.sources)
        return train, test, f"{specs[0].label} (last 30%)", "real motion capture", {"train": None, "test": None}
    d = datasets.synthetic_catches(n_trials=args.trials + 1, seed=args.seed)
    train = PoseData(Y=d.poses.Y[: d.trials[-1][0]], skeleton=d.skeleton, fps=d.poses.fps,
                     trials=d.trials[:-1], rig=d.poses.rig, sources=d.poses.sources[:-1])
    balls = {"train": d.ball[slice(*d.trials[0])], "test": d.ball[slice(*d.trials[-1])]}
    return (train, d.poses.trial(len(d.trials) - 1), "held-out synthetic catch", "the built-in synthetic catches",
            balls)


def cmd_demo(args) -> int:
    """``gplvm-ik demo``: the paper's experiment end to end: train, solve, figures, metrics, motions, report."""
    require("matplotlib", "plots", "the demo (its figures)")  # before training, not after
    gltf_wanted(args)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    train, test, test_label, what, balls = _demo_data(args)
    print(f"gplvm-ik demo on {what}: {len(train.trials)} training trial(s), {len(train.Y)} frames, "
          f"D = {train.Y.shape[1]}; held out: {test_label} ({len(test.Y)} frames)")
    if args.bvh:
        check_same_layout(train, test, test_label)
    mm, unit = infer_mm_per_unit(train.skeleton)
    model, seconds = fit_model(train, args.latent_dim, args.max_iters, args.seed, progress=True,
                               **sparse_kind(args, {}))
    print(f"trained in {seconds:.1f} s: {model.fit_iterations} SCG iterations ({model.fit_status}), "
          f"L_GP = {model.objective():.6g}, alpha = {model.alpha:.4g}, beta = {model.beta:.4g}, "
          f"gamma = {model.gamma:.4g}")
    model.save(out / "model.gplvm")
    train.skeleton.save(out / "model.skel")

    train_trial = train.trial(0)
    runs = {}
    for name, data, label in [("train", train_trial, "training trial 0"), ("test", test, test_label)]:
        ours, targets = solve_test("sgplvm", model, train, data, progress=True)
        dls, _ = solve_test("dls", model, train, data)
        runs[name] = (data, label, targets[:, 0], ours, dls)  # the right hand's path [T, 3]
        for kind, Y in (("truth", data.Y), ("ik", ours.Y), ("dls", dls.Y)):
            data.to_bvh(out / f"{name}_{kind}.bvh", Y)
            if args.gltf:
                data.to_gltf(out / f"{name}_{kind}.glb", Y, mm / 1000)

    from gplvm_ik import plots
    plots.latent_space(out / "fig1_latent.png", model, train.trials,
                       solved={"IK, training trial": runs["train"][3].X, "IK, held-out test": runs["test"][3].X})
    metrics = {"data": what, "mm_per_unit": mm, "unit": unit, "train_frames": int(len(train.Y)),
               "train_seconds": seconds, "latent_dim": args.latent_dim,
               "train_jump_ratio": evaluation.training_jump_ratio(model.X, train.trials), "results": {}}
    units = "m" if unit == "metres" else "file units"
    for fig, name in [("fig2_train_ik.png", "train"), ("fig3_test_ik.png", "test")]:
        data, label, targets, ours, dls = runs[name]
        e_ours = evaluation.pose_errors_deg(data.skeleton, ours.Y, data.Y)
        e_dls = evaluation.pose_errors_deg(data.skeleton, dls.Y, data.Y)
        plots.ik_result(out / fig, data.fps, targets, data.skeleton.effector_positions(ours.Y), e_ours,
                        f"IK on {label}", data.skeleton.effector_positions(dls.Y), e_dls, units=units)
        metrics["results"][name] = {
            "label": label,
            "sgplvm": test_metrics("sgplvm", ours, data, label, mm, model, train),
            "dls": test_metrics("dls", dls, data, label, mm),
        }
    test_data, test_label, test_targets, test_ours, test_dls = runs["test"]
    plots.pose_strip(out / "fig4_poses.png", test_data.skeleton,
                     {"truth": test_data.Y, "scaled GPLVM IK": test_ours.Y, "DLS": test_dls.Y}, test_targets,
                     title=f"Poses on {test_label}")
    write_json(out / "metrics.json", metrics)
    views = [report.trajectory_view(label, data.skeleton, data.fps, targets,
                                    {"truth": data.Y, "scaled GPLVM IK": ours.Y, "DLS": dls.Y}, ball=balls[name])
             for name, (data, label, targets, ours, dls) in reversed(runs.items())]  # the held-out path first
    figures = [(out / "fig1_latent.png", "the learned latent space",
                "Background: the model's predictive precision (lighter = more certain). Coloured lines: the "
                "training trials; red crosses: training points; cyan and yellow: the latent paths IK chose for "
                "the training and held-out trajectories."),
               (out / "fig2_train_ik.png", "IK on a training trajectory", ""),
               (out / "fig3_test_ik.png", "IK on a held-out trajectory", ""),
               (out / "fig4_poses.png", "poses on the held-out trajectory",
                "Stick figures at evenly spaced frames: the truth, our IK and DLS, the true pose in grey behind.")]
    report.write_report(out / "report.html", metrics, what, views, figures)
    for name in ("train", "test"):
        r = metrics["results"][name]
        s, d = r["sgplvm"], r["dls"]
        print(f"{r['label']}: scaled GPLVM IK hand error max {s['hand_err_mm']['max']:.3g} mm, pose error "
              f"{s['pose_err_deg']['mean']:.3g} deg mean, latent jump ratio {s['latent_jump_ratio']:.3g}, "
              f"{s['ms_per_frame']['median']:.3g} ms/frame; DLS pose error {d['pose_err_deg']['mean']:.3g} deg")
    if metrics["train_jump_ratio"] is not None:
        print(f"latent jump ratio: the path's largest latent step over the training paths' median step; the training "
              f"paths' own is {metrics['train_jump_ratio']:.3g} (near it: the path moves as the data does; far "
              "above it: it jumps across the latent space)")
    print(f"wrote {out}/: fig1_latent.png fig2_train_ik.png fig3_test_ik.png fig4_poses.png metrics.json model.gplvm "
          f"model.skel *_ik.bvh *_dls.bvh *_truth.bvh{' (and .glb)' if args.gltf else ''} report.html")
    return 0

"""Benchmark: drag-to-pose latency of `gplvm-ik pose` in a real browser.

A model of N = 500 frames of the Character Creator trials (both arms:
right_hand, left_hand, head; the synthetic catches, right_hand only, when
../shared is absent) is served by `gplvm-ik pose` (its default budget,
max_ms = 8) and its page loaded in headless Chromium. right_hand is dragged
along a circle by real mouse events at 60 Hz, with 1, 2 and 3 goals: alone,
with left_hand pinned, with left_hand and head pinned. The page records, for
every drag event, the time from the event to the end of drawing the first
pose that answers it (the server coalesces drags that come faster than it
solves, so one pose may answer several events); the browser shows it at its
next display frame. Printed per case: median, p95, p99 and max of that
latency and its two parts (event to the page's handler; handler to pose
drawn), the server's own solve time per pose (median, p99), poses per event
and frames the budget cut short.

Usage: python bench/bench_pose.py [--events 240] [--screenshot docs/images/pose.png]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import pathlib
import sys
import tempfile

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))  # the browser helpers of the tests

import gplvm_ik  # noqa: E402
from browser import CHROMIUM, Browser, PoseProcess  # noqa: E402
from gplvm_ik import datasets  # noqa: E402
from gplvm_ik.mocap import subsample  # noqa: E402

SHARED = HERE.parent.parent / "shared" / "data" / "cmu"


def model_files(folder: pathlib.Path, frames: int, iters: int):
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if files:
        data = gplvm_ik.PoseData.concatenate([gplvm_ik.load_bvh(f).to_features(25.0, joints="arms") for f in files])
        what = f"{len(files)} Character Creator trials, joints='arms'"
    else:
        data = datasets.synthetic_catches(n_trials=40, seed=0).poses
        what = "synthetic catches (right_hand only)"
    data = subsample(data, frames)
    model = gplvm_ik.ScaledGPLVM(2).fit(data, max_iters=iters, seed=0, progress=False)
    model.save(folder / "pose.gplvm")
    data.skeleton.save(folder / "pose.skel")
    return folder / "pose.gplvm", folder / "pose.skel", what, len(data.Y), data.skeleton.effectors


def stats(values) -> dict:
    v = np.asarray(values, float)
    if not len(v):
        return {}
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "p99": float(np.percentile(v, 99)),
            "max": float(v.max()), "n": int(len(v))}


async def one_case(browser, url, pins, events, shot=None):
    page = await browser.page(url)
    await page.wait_for("window.gplvmPose.ready")
    for name in pins:
        await page.click(f"input[data-effector='{name}']")
        await page.wait_for(f"window.gplvmPose.log.some(p => p.solved.effectors.includes('{name}'))")
    h = (await page.evaluate("window.gplvmPose.handles()"))["right_hand"]
    await page.evaluate("window.gplvmPose.latencies.length = 0")
    start = len(await page.evaluate("window.gplvmPose.log"))
    radius = 45.0
    await page.mouse("mousePressed", h["x"], h["y"])
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    for i in range(1, events + 1):
        a = 2 * math.pi * i / events * 2  # two turns
        await page.mouse("mouseMoved", h["x"] + radius * math.sin(a), h["y"] - radius * (1 - math.cos(a)) * 0.8)
        if shot is not None and i == events // 3:
            await page.wait_for("(function (s) { const l = s.log[s.log.length - 1]; return l && l.seq >= s.sent; })"
                                "(window.gplvmPose)")
            await page.screenshot(shot, clip={"x": 0, "y": 0, "width": 1240, "height": 820})
        wait = t0 + i / 60.0 - loop.time()  # a 60 Hz mouse
        if wait > 0:
            await asyncio.sleep(wait)
    await page.mouse("mouseReleased", h["x"], h["y"])
    await page.wait_for("(function (s) { const l = s.log[s.log.length - 1]; return l && l.seq >= s.sent; })"
                        "(window.gplvmPose)")
    latencies = await page.evaluate("window.gplvmPose.latencies")
    stages = np.array(await page.evaluate("window.gplvmPose.stages"), float).reshape(-1, 2)[-events:]
    log = (await page.evaluate("window.gplvmPose.log.map(p => [p.ms, p.status, p.error_mm, p.solved.effectors])"))
    log = log[start:]
    dragged = [p for p in log if "right_hand" in p[3]]
    return {"goals": len(pins) + 1, "pinned": list(pins), "latency_ms": stats(latencies[:events]),
            "event_to_handler_ms": stats(stages[:, 0]), "handler_to_drawn_ms": stats(stages[:, 1]),
            "solve_ms": stats([p[0] for p in dragged]), "poses": len(dragged), "events": events,
            "deadline_frames": sum(p[1] == "deadline" for p in dragged),
            "max_goal_error_mm": max(p[2] for p in dragged), "console_errors": page.console_errors}


async def run(url, effectors, events, shot):
    cases = [()]
    if "left_hand" in effectors:
        cases.append(("left_hand",))
    if "left_hand" in effectors and "head" in effectors:
        cases.append(("left_hand", "head"))
    out = []
    with tempfile.TemporaryDirectory() as profile:
        async with Browser(pathlib.Path(profile), window=(1280, 900)) as browser:
            await one_case(browser, url, (), 30)  # warm up: first solves build the solvers
            for pins in cases:
                out.append(await one_case(browser, url, pins, events, shot if len(pins) == 2 else None))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=500)
    ap.add_argument("--iters", type=int, default=200)
    ap.add_argument("--events", type=int, default=240)
    ap.add_argument("--screenshot", help="save a screenshot of the page mid-drag (3 goals) here")
    ap.add_argument("--json", default=str(HERE / "results" / "pose.json"))
    args = ap.parse_args()
    if CHROMIUM is None:
        print("bench_pose: no chromium on PATH (bash tools/system_deps.sh --browser installs it)")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        model, skel, what, N, effectors = model_files(pathlib.Path(tmp), args.frames, args.iters)
        print(f"Drag-to-pose latency in headless Chromium: {what}, N = {N}, effectors {', '.join(effectors)}; "
              f"{args.events} drag events at 60 Hz per case, the server's default budget (max_ms = 8)")
        with PoseProcess("--model", str(model), "--skeleton", str(skel)) as server:
            rows = asyncio.run(run(server.url, effectors, args.events, args.screenshot))
    print(f"{'goals':>5} | {'event to pose drawn, ms: median':>31} {'p95':>6} {'p99':>6} {'max':>6} | "
          f"{'solve ms median':>15} {'p99':>6} | poses/events | budget cut | max goal error mm")
    for r in rows:
        lat, sol = r["latency_ms"], r["solve_ms"]
        print(f"{r['goals']:5d} | {lat['median']:31.2f} {lat['p95']:6.2f} {lat['p99']:6.2f} {lat['max']:6.2f} | "
              f"{sol['median']:15.2f} {sol['p99']:6.2f} | {r['poses']:5d}/{r['events']:<6d} | "
              f"{r['deadline_frames']:10d} | {r['max_goal_error_mm']:.2g}")
        a, b = r["event_to_handler_ms"], r["handler_to_drawn_ms"]
        print(f"      where it goes: event to the page's handler {a['median']:.2f} / p99 {a['p99']:.2f} ms, handler "
              f"to pose drawn (WebSocket both ways, the server, the solve, drawing) {b['median']:.2f} / p99 "
              f"{b['p99']:.2f} ms")
        if r["console_errors"]:
            print("   console errors:", r["console_errors"])
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump({"model": what, "N": N, "cases": rows}, f, indent=2)
    if args.screenshot:
        print(f"wrote {args.screenshot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

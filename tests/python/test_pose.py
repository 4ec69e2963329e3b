"""gplvm-ik pose: the posing session (pins, coalescing, keyframes, the
path and its BVH, message validation), the server's Host and Origin checks,
a fuzz of malformed messages, the time budget, and the page in real headless
Chromium: drags by real mouse events whose every drawn pose equals
IKSolver's answer for the same goals. With two models (style blending) the
session's blend weight, its validation, and the page's blend slider."""

from __future__ import annotations

import asyncio
import http.server
import json
import re
import socket
import subprocess
import struct
import sys
import threading
import time

import numpy as np
import pytest
from browser import CHROMIUM, SKIP_REASON, Browser, PoseProcess, off_machine
from conftest import SHARED

import gplvm_ik
from gplvm_ik import datasets, rotations
from gplvm_ik.mocap import subsample
from gplvm_ik.ik import IKSolver
from gplvm_ik.pose import MessageError, PoseModel, PoseSession, path_goals
from gplvm_ik.pose.session import Keyframe

RIG = SHARED / "data" / "cmu" / "006_02.bvh"
needs_browser = pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)


def _fit(data, iters=100):
    return gplvm_ik.ScaledGPLVM(2).fit(data, max_iters=iters, seed=0, progress=False)


@pytest.fixture(scope="module")
def synthetic():
    """A small model of the synthetic catches: one effector, right_hand."""
    d = datasets.synthetic_catches(n_trials=3, seed=1)
    return _fit(d.poses), d.skeleton


@pytest.fixture(scope="module")
def rig():
    """A model of a Character Creator trial with both arms: right_hand, left_hand, head."""
    if not RIG.is_file():
        pytest.skip(f"no {RIG} (the shared CMU data)")
    d = subsample(gplvm_ik.load_bvh(RIG).to_features(joints="arms"), 150)
    return _fit(d), d.skeleton


def _save(pair, folder):
    """A (model, skeleton) pair as files in folder: (model path, skeleton path)."""
    model, skeleton = pair
    model.save(folder / "m.gplvm")
    skeleton.save(folder / "m.skel")
    return folder / "m.gplvm", folder / "m.skel"


@pytest.fixture(params=["synthetic", "rig"])
def files(request, tmp_path):
    return _save(request.getfixturevalue(request.param), tmp_path)


def _msg(**kw) -> str:
    return json.dumps(kw)


def _solve_all(session):
    out = []
    plan = session.take()
    while plan is not None:
        out.append(session.run(plan))
        plan = session.take()
    return out


def _ik(shared: PoseModel, names, blend=None) -> IKSolver:
    """The IKSolver the server solves these goals with, at the blend weight
    ``blend`` of its second model (None: one model)."""
    model = shared.model if blend is None else shared.models
    return IKSolver(model, shared.skeleton, tuple(names), blend=blend, restarts=shared.restarts)


def _replay(shared: PoseModel, poses) -> None:
    """Every pose answer equals IKSolver's: the same goals, in the order the
    server solved them, through IKSolver(model, skeleton, subset).stream()
    (with two models, IKSolver([a, b], ..., blend=s) at the answer's s)
    started where the server started its stream."""
    stream = None
    for p in poses:
        names = tuple(p["solved"]["effectors"])
        blend = p.get("blend")
        if not names:
            x, y = _ik(shared, shared.effectors[:1], blend).start()
            stream = None
        else:
            if p["start"] is not None:
                solver = _ik(shared, names, blend)
                stream = solver.stream(np.array(p["start"]["x"]), np.array(p["start"]["y"]))
            assert stream is not None, "a pose of goals without a stream start"
            o = {k: np.array(v) for k, v in p["solved"]["orientations"].items()}
            r = stream.step(np.array(p["solved"]["targets"]), orientation=o or None)
            x, y = r.x, r.y
            for e, t in zip(names, p["solved"]["targets"]):  # every goal met, < 1 mm
                dist = np.linalg.norm(shared.skeleton.effector_positions(np.array(p["y"]), e) - t)
                assert dist * shared.mm_per_unit < 1.0, (e, dist)
        np.testing.assert_allclose(p["x"], x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(p["y"], y, rtol=0, atol=1e-9)
        np.testing.assert_allclose(p["joints"], shared.skeleton.joint_positions(y), rtol=0, atol=1e-9)


# -- the session ------------------------------------------------------------------

def test_the_first_answer_is_the_home_pose_and_drags_are_coalesced(synthetic):
    model, skeleton = synthetic
    shared = PoseModel(model, skeleton)
    s = PoseSession(shared)
    home = _solve_all(s)
    assert [p["status"] for p in home] == ["home"] and home[0]["solved"]["effectors"] == []
    np.testing.assert_array_equal(home[0]["y"], IKSolver(model, skeleton).start()[1])
    hand = skeleton.effector_positions(np.array(home[0]["y"]))
    path = hand + np.outer(np.linspace(0, 1, 12), [0.1, 0.05, -0.05])
    for i, t in enumerate(path[:6]):  # faster than the solver: only the latest is solved
        s.handle(_msg(type="drag", effector="right_hand", target=t.tolist(), seq=i))
    first = _solve_all(s)
    assert len(first) == 1 and first[0]["seq"] == 5 and first[0]["start"] is not None
    np.testing.assert_array_equal(first[0]["solved"]["targets"], [path[5]])
    answers = list(first)
    for i, t in enumerate(path[6:], start=6):
        s.handle(_msg(type="drag", effector="right_hand", target=t.tolist(), seq=i))
        answers += _solve_all(s)
    assert [a["seq"] for a in answers] == [5, 6, 7, 8, 9, 10, 11]
    assert all(a["start"] is None for a in answers[1:])  # one stream along the drag
    s.handle(_msg(type="release", effector="right_hand", seq=12))
    answers += _solve_all(s)  # free again, nothing pinned: home
    assert answers[-1]["status"] == "home"
    _replay(shared, home + answers)


def test_pins_hold_while_another_handle_moves_and_each_goal_set_has_its_solver(rig):
    model, skeleton = rig
    shared = PoseModel(model, skeleton)
    s = PoseSession(shared)
    poses = _solve_all(s)
    rh = np.array(poses[0]["effector_positions"]["right_hand"])
    s.handle(_msg(type="pin", effector="right_hand", pinned=True, target=(rh + [3.0, 5.0, 0.0]).tolist(), seq=0))
    poses += _solve_all(s)
    head = np.array(poses[-1]["effector_positions"]["head"])
    for i in range(5):
        s.handle(_msg(type="drag", effector="head", target=(head + [1.0 * i, -1.0 * i, 0.5 * i]).tolist(), seq=1 + i))
        poses += _solve_all(s)
    assert poses[-1]["solved"]["effectors"] == ["right_hand", "head"]
    np.testing.assert_allclose(poses[-1]["solved"]["targets"][0], rh + [3.0, 5.0, 0.0])
    hand_now = skeleton.effector_positions(np.array(poses[-1]["y"]), "right_hand")
    assert np.linalg.norm(hand_now - (rh + [3, 5, 0])) * shared.mm_per_unit < 1e-3  # the pin stayed put
    # The head's orientation goal: held and turned by 20 degrees about the vertical.
    q = np.array(poses[-1]["effector_orientations"]["head"])
    turn = np.array([np.cos(np.radians(10)), 0, np.sin(np.radians(10)), 0])
    goal = rotations.multiply(turn, q)
    s.handle(_msg(type="orient", effector="head", orientation=goal.tolist(), seq=9))
    poses += _solve_all(s)
    assert poses[-1]["orientation_error"] < 1e-5 and poses[-1]["solved"]["orientations"]["head"]
    s.handle(_msg(type="release", effector="head", seq=10))
    poses += _solve_all(s)
    assert poses[-1]["solved"]["effectors"] == ["right_hand"] and poses[-1]["start"] is not None
    _replay(shared, poses)
    assert set(shared._solvers) >= {(("right_hand",), None), (("right_hand", "head"), None)}  # (goals, no blend)


def test_keyframes_give_the_interpolated_path_solve_trajectory_solves_and_its_bvh(rig, tmp_path):
    model, skeleton = rig
    shared = PoseModel(model, skeleton)
    s = PoseSession(shared, token="t")
    home = _solve_all(s)[0]
    rh, lh = (np.array(home["effector_positions"][e]) for e in ("right_hand", "left_hand"))
    with pytest.raises(MessageError, match="pin at least one"):
        s.handle(_msg(type="keyframe", time=0))
    for t, dx in ((0.0, 0.0), (1.0, 8.0), (0.4, 3.0)):
        s.handle(_msg(type="pin", effector="right_hand", pinned=True, target=(rh + [dx, dx / 2, 0]).tolist()))
        s.handle(_msg(type="pin", effector="left_hand", pinned=True, target=(lh - [dx / 3, 0, 0]).tolist()))
        reply = s.handle(_msg(type="keyframe", time=t))
    assert [k["time"] for k in reply[0]["keyframes"]] == [0.0, 0.4, 1.0]
    s.handle(_msg(type="pin", effector="right_hand", pinned=False))
    with pytest.raises(MessageError, match="same pinned handles"):
        s.handle(_msg(type="keyframe", time=2.0))
    with pytest.raises(MessageError, match="solve a path first"):
        s.handle(_msg(type="export"))
    s.handle(_msg(type="path"))
    plans = []
    plan = s.take()
    while plan is not None:
        plans.append(plan.kind)
        result = s.run(plan)
        plan = s.take()
        if result["type"] == "path":
            path = result
    assert plans[0] == "path"
    times = np.array(path["times"])
    assert len(times) == 26 and times[0] == 0 and times[-1] == 1.0 and np.allclose(np.diff(times), 0.04)
    T = np.array(path["targets"])  # [T, 2, 3]: linear between keyframes, exact at them
    np.testing.assert_allclose(T[0, 0], rh, atol=1e-12)
    np.testing.assert_allclose(T[10, 0], rh + [3, 1.5, 0], atol=1e-12)  # 0.4 s
    np.testing.assert_allclose(T[5, 0], rh + [1.5, 0.75, 0], atol=1e-12)  # halfway to it
    np.testing.assert_allclose(T[-1, 1], lh - [8 / 3, 0, 0], atol=1e-12)
    ref = IKSolver(model, skeleton, ("right_hand", "left_hand")).solve_trajectory(T)
    np.testing.assert_allclose(path["y"], ref.Y, rtol=0, atol=1e-9)
    assert max(path["errors_mm"]) < 1.0
    url = s.handle(_msg(type="export"))[0]["url"]
    assert url == "/export/t.bvh"
    (tmp_path / "p.bvh").write_bytes(s.bvh)
    back = gplvm_ik.load_bvh(tmp_path / "p.bvh")
    assert back.num_frames == 26 and abs(back.fps - 25.0) < 1e-6
    np.testing.assert_allclose(back.joint_positions(), skeleton.joint_positions(ref.Y), atol=1e-4 * shared.size)


def test_path_goals_slerp_orientations_between_keyframes():
    q0, q1 = np.array([1.0, 0, 0, 0]), np.array([np.cos(0.5), 0, np.sin(0.5), 0])
    keys = [Keyframe(0.0, {"head": np.zeros(3)}, {"head": q0}), Keyframe(0.2, {"head": np.ones(3)}, {"head": q1})]
    times, targets, orientations = path_goals(keys, ("head",), 25.0)
    assert len(times) == 6 and targets.shape == (6, 1, 3)
    np.testing.assert_allclose(orientations["head"][[0, -1]], [q0, q1], atol=1e-12)
    mid = orientations["head"][2]  # 0.08 s: 40% of the turn of 1 radian
    np.testing.assert_allclose(mid, [np.cos(0.2), 0, np.sin(0.2), 0], atol=1e-12)


BAD_MESSAGES = [
    ("", "not JSON"), ("{", "not JSON"), ("[1, 2]", "JSON object"), ("null", "JSON object"), ('"drag"', "JSON object"),
    ('{"type": "fly"}', "unknown message type"), ('{"type": 3}', "unknown message type"), ("{}", "unknown message"),
    ('{"type": "drag", "effector": "right_hand"}', "needs 'target'"),
    ('{"type": "drag", "effector": "tail", "target": [0, 0, 0]}', "unknown effector"),
    ('{"type": "drag", "effector": ["right_hand"], "target": [0, 0, 0]}', "unknown effector"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, 0]}', "list of 3"),
    ('{"type": "drag", "effector": "right_hand", "target": "0,0,0"}', "list of 3"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, 0, NaN]}', "NaN"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, Infinity, 0]}', "Infinity"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, 1e400, 0]}', "finite"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, true, 0]}', "number"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, null, 0]}', "number"),
    ('{"type": "drag", "effector": "right_hand", "target": [1e12, 0, 0]}', "100 body sizes"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, 0, 0], "extra": 1}', "no field 'extra'"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, 0, 0], "seq": -1}', "seq"),
    ('{"type": "drag", "effector": "right_hand", "target": [0, 0, 0], "seq": 1.5}', "seq"),
    ('{"type": "pin", "effector": "right_hand", "pinned": 1}', "true or false"),
    ('{"type": "orient", "effector": "right_hand", "orientation": [0, 0, 0, 0]}', "length about 1"),
    ('{"type": "keyframe", "time": -1}', "time must be"), ('{"type": "keyframe", "time": "1"}', "number"),
    ('{"type": "keyframe_delete", "index": 0}', "index"), ('{"type": "path"}', "two keyframes"),
    ("[" * 100000 + "]" * 100000, "too long"), ("[" * 20000 + "]" * 20000, "not JSON"),
    ('{"type": "blend", "s": 0.5}', "one model"),
]


@pytest.mark.parametrize("text,why", BAD_MESSAGES, ids=range(len(BAD_MESSAGES)))
def test_a_bad_message_is_refused_with_a_reason_and_changes_nothing(synthetic, text, why):
    s = PoseSession(PoseModel(*synthetic))
    _solve_all(s)
    before = (dict(s.targets), set(s.pinned), s.dragging, s.seq)
    with pytest.raises(MessageError, match=why):
        s.handle(text)
    assert (dict(s.targets), set(s.pinned), s.dragging, s.seq) == before and s.take() is None


# -- the server -------------------------------------------------------------------

try:
    import aiohttp
except ImportError:  # the optional extra gplvm_ik[pose]
    aiohttp = None
needs_aiohttp = pytest.mark.skipif(aiohttp is None, reason="aiohttp is not installed (pip install gplvm_ik[pose]; "
                                                           "make test installs it)")


def test_without_the_extra_the_command_says_what_to_install(tmp_path):
    code = ("import sys; sys.modules['aiohttp'] = None; from gplvm_ik.cli import main; "
            "sys.exit(main(['pose', '--model', 'm.gplvm']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == ["gplvm-ik pose: error: the posing server needs the optional extra: "
                                             "pip install 'gplvm_ik[pose]' (aiohttp is missing)"]


@pytest.fixture
def server(synthetic):
    if aiohttp is None:
        pytest.skip("aiohttp is not installed (pip install gplvm_ik[pose])")
    """A running server (in this process's event loop) and its address."""
    from gplvm_ik.pose import server as pose_server

    class Running:
        pass

    async def start(max_ms=None, model=None, **options):
        shared = PoseModel(synthetic[0] if model is None else model, synthetic[1], max_ms=max_ms, **options)
        r = Running()
        r.log = []
        r.server, r.runner, r.url = await pose_server.start(shared, "127.0.0.1", 0, log=_Log(r.log))
        r.port = int(r.url.rstrip("/").rsplit(":", 1)[1])
        r.shared = shared
        return r
    return start


class _Log:
    def __init__(self, lines):
        self.lines = lines

    def write(self, text):
        self.lines.append(text)

    def flush(self):
        pass


def _raw(port: int, request: bytes) -> bytes:
    """One raw HTTP request; the response's head and body (by its Content-Length)."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as c:
        c.sendall(request)
        out = b""
        while True:
            chunk = c.recv(65536)
            out += chunk
            head, sep, body = out.partition(b"\r\n\r\n")
            length = [int(v) for k, v in (line.split(b":", 1) for line in head.split(b"\r\n")[1:] if b":" in line)
                      if k.strip().lower() == b"content-length"]
            if not chunk or (sep and length and len(body) >= length[0]):
                return out


def test_a_foreign_host_or_origin_is_refused_with_an_error(server):
    async def scenario():
        r = await server()
        loop = asyncio.get_running_loop()
        try:
            def ask(host, extra=b""):
                return _raw(r.port, b"GET / HTTP/1.1\r\nHost: " + host + b"\r\nConnection: close\r\n" + extra + b"\r\n")
            good = await loop.run_in_executor(None, ask, f"127.0.0.1:{r.port}".encode())
            assert good.startswith(b"HTTP/1.1 200") and b"Content-Security-Policy" in good
            for host in (b"evil.example", f"evil.example:{r.port}".encode(), f"127.0.0.1.nip.io:{r.port}".encode(),
                         f"localhost:{r.port + 1}".encode(), b""):
                bad = await loop.run_in_executor(None, ask, host)
                assert bad.startswith(b"HTTP/1.1 403"), (host, bad[:200])
                assert b'"type": "error"' in bad and b"refused" in bad
            upgrade = (b"Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
                       b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nOrigin: http://evil.example\r\n")
            bad = await loop.run_in_executor(None, lambda: _raw(r.port, f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{r.port}"
                                                                f"\r\nConnection: Upgrade\r\n".encode() + upgrade
                                                                + b"\r\n"))
            assert bad.startswith(b"HTTP/1.1 403") and b"Origin" in bad
            async with aiohttp.ClientSession() as http:
                with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                    await http.ws_connect(r.url + "ws", origin=f"http://localhost:{r.port + 1}")
                assert refused.value.status == 403
                async with http.ws_connect(r.url + "ws", origin=f"http://localhost:{r.port}") as ws:
                    assert json.loads((await ws.receive()).data)["type"] == "init"
            assert len(r.server.refused) == 7 and "refused" in "".join(r.log)
        finally:
            await r.runner.cleanup()
    asyncio.run(scenario())


def _fuzz_messages(rng, n, effectors, centre):
    """n messages, most of them malformed, as (text or bytes, expected valid)."""
    valid_kinds = [lambda: {"type": "drag", "effector": str(rng.choice(effectors)),
                            "target": (centre + rng.normal(0, 0.3, 3)).tolist()},
                   lambda: {"type": "release", "effector": str(rng.choice(effectors))},
                   lambda: {"type": "pin", "effector": str(rng.choice(effectors)), "pinned": bool(rng.integers(2))}]
    junk = ["", "{", "}", "null", "[]", "1e999", "NaN", '"x"', '{"type":null}', '{"type":"drag"}', "\u0000",
            '{"type":"drag","effector":"right_hand","target":[0,0,"a"]}', "[" * 5000, '{"type":"home","x":1}',
            '{"type":"orient","effector":"right_hand","orientation":[1,1,1]}', '{"type":"keyframe_delete","index":7}']
    out = []
    for i in range(n):
        k = rng.integers(10)
        if k < 3:
            msg = valid_kinds[int(rng.integers(3))]()
            out.append((json.dumps(msg), True))
        elif k < 5:
            out.append((str(rng.choice(junk)), False))
        elif k < 7:  # a valid message, then broken
            msg = valid_kinds[int(rng.integers(3))]()
            key = str(rng.choice(list(msg)))
            bad = [None, "x" * int(rng.integers(1, 50)), {}, [1, 2], -1] + ([] if key == "pinned" else [True])
            msg[key] = bad[int(rng.integers(len(bad)))]
            text = json.dumps(msg)
            out.append((text, False))
        elif k < 8:
            raw = bytes(rng.integers(0, 256, int(rng.integers(1, 200)), dtype=np.uint8))
            out.append((raw, False))
        elif k < 9:
            text = json.dumps(valid_kinds[0]())
            cut = int(rng.integers(1, len(text)))
            out.append((text[:cut], False))
        else:
            out.append((json.dumps({"type": "drag", "effector": "right_hand", "target": [0.0, 0.0, 0.0],
                                    "pad": "x" * int(rng.integers(1, 70000))}), False))
    return out


def test_a_fuzz_of_ten_thousand_messages_leaves_the_server_answering(server, rng):
    async def scenario():
        r = await server()
        shared = r.shared
        messages = _fuzz_messages(rng, 10_000, shared.effectors + ["left_hand"], shared.centre)
        valid = [m for m, ok in messages if ok]
        invalid = len(messages) - len(valid)
        try:
            async with aiohttp.ClientSession() as http:
                async with http.ws_connect(r.url + "ws", max_msg_size=0) as ws:
                    assert json.loads((await ws.receive()).data)["type"] == "init"
                    counts = {"error": 0, "pose": 0}
                    done = asyncio.Event()

                    async def read():
                        async for msg in ws:
                            reply = json.loads(msg.data)
                            counts[reply["type"]] = counts.get(reply["type"], 0) + 1
                            if reply["type"] == "pose" and reply["seq"] == 999_999:
                                done.set()
                                return
                    reader = asyncio.ensure_future(read())
                    for text, _ in messages:
                        if isinstance(text, bytes):
                            await ws.send_bytes(text)
                        else:
                            await ws.send_str(text)
                    hand = (shared.centre + [0.05, 0.0, 0.0]).tolist()
                    await ws.send_str(json.dumps({"type": "drag", "effector": "right_hand", "target": hand,
                                                  "seq": 999_999}))
                    await asyncio.wait_for(done.wait(), 120)
                    reader.cancel()
            # Every malformed message got its error; valid drags came faster
            # than the solver and were coalesced into far fewer poses.
            # (Release and pin of 'left_hand', which this skeleton lacks, are errors too.)
            unknown = sum(1 for m in valid if '"left_hand"' in m)
            assert counts["error"] == invalid + unknown
            assert 1 <= counts["pose"] <= len(valid) + 2
        finally:
            await r.runner.cleanup()
    asyncio.run(scenario())


def test_a_budget_cuts_answers_short_and_still_meets_the_goals(server):
    async def scenario():
        r = await server(max_ms=0.0)  # no time at all: the warm start projected onto the goals
        try:
            async with aiohttp.ClientSession() as http:
                async with http.ws_connect(r.url + "ws") as ws:
                    await ws.receive()
                    home = json.loads((await ws.receive()).data)
                    hand = np.array(home["effector_positions"]["right_hand"])
                    statuses = []
                    for i in range(8):
                        await ws.send_str(json.dumps({"type": "drag", "effector": "right_hand", "seq": i,
                                                      "target": (hand + [0.02 * i, 0.01 * i, 0]).tolist()}))
                        p = json.loads((await ws.receive()).data)
                        statuses.append(p["status"])
                        assert p["type"] == "pose" and p["error_mm"] < 1.0
            assert statuses.count("deadline") >= 7
        finally:
            await r.runner.cleanup()
    asyncio.run(scenario())


# -- the page in headless Chromium ----------------------------------------------------

def _path_from(h, dx, dy, steps):
    return [(h["x"] + dx * i / steps, h["y"] + dy * i / steps) for i in range(steps + 1)]


async def _settle(page):
    """Until the page has drawn the answer to the last message it sent."""
    await page.wait_for("(function (s) { const l = s.log[s.log.length - 1];"
                        " return l && l.seq >= s.sent; })(window.gplvmPose)", 60)


@needs_browser
@needs_aiohttp
def test_dragging_in_the_browser_shows_exactly_iksolvers_poses(files, tmp_path):
    model_path, skel_path = files
    model, skeleton = gplvm_ik.ScaledGPLVM.load(model_path), gplvm_ik.Skeleton.load(skel_path)
    shared = PoseModel(model, skeleton)

    async def scenario(url):
        async with Browser(tmp_path / "profile") as b:
            page = await b.page(url)
            await page.wait_for("window.gplvmPose.ready")
            h = await page.evaluate("window.gplvmPose.handles()")
            await page.drag(_path_from(h["right_hand"], 60, -40, 24))
            await _settle(page)
            await page.click("input[data-effector='right_hand']")  # pin it where it was dragged
            await _settle(page)
            if "head" in h:
                h = await page.evaluate("window.gplvmPose.handles()")
                await page.drag(_path_from(h["head"], -25, 15, 16))
                await _settle(page)
            log = await page.evaluate("window.gplvmPose.log")
            errors = await page.evaluate("window.gplvmPose.errors")
            await page.screenshot(tmp_path / "pose.png")
            return log, errors, page.console_errors, page.requests

    with PoseProcess("--model", str(model_path), "--skeleton", str(skel_path), "--no-budget") as server:
        log, errors, console, requests = asyncio.run(scenario(server.url))
    # The drag first: what the page drew.
    assert errors == [] and console == [], (errors, console)
    sets = [tuple(p["solved"]["effectors"]) for p in log]
    assert sets[0] == () and ("right_hand",) in sets
    pinned = [p for p in log if p["solved"]["effectors"] == ["right_hand"]]
    assert pinned, "no pose with right_hand as the only goal"
    if "head" in skeleton.effectors:
        assert ("right_hand", "head") in sets
        both = [p for p in log if tuple(p["solved"]["effectors"]) == ("right_hand", "head")]
        # The pinned hand stays where it was pinned while the head moves.
        assert len({tuple(p["solved"]["targets"][0]) for p in both}) == 1
        assert len({tuple(p["solved"]["targets"][1]) for p in both}) > 3
    assert len(log) > 10
    _replay(shared, log)
    # Then the network: the page asked its own server for everything, and nothing off the machine.
    origin = server.url.rstrip("/")
    assert off_machine(requests) == [], f"the page made network requests: {off_machine(requests)}"
    assert all(u.startswith(origin) or u.startswith(origin.replace("http", "ws")) for u in requests), requests


@needs_browser
@needs_aiohttp
def test_keyframes_in_the_browser_solve_play_and_export(rig, tmp_path):
    model, skeleton = rig
    model_path, _ = _save(rig, tmp_path)

    async def scenario(url):
        async with Browser(tmp_path / "profile") as b:
            page = await b.page(url)
            await page.wait_for("window.gplvmPose.ready")
            await page.click("input[data-effector='right_hand']")
            await _settle(page)
            await page.evaluate("document.querySelector('[data-role=time]').value = '0'")
            await page.click("[data-role=add-key]")
            h = await page.evaluate("window.gplvmPose.handles()")
            await page.drag(_path_from(h["right_hand"], 50, 50, 8))
            await _settle(page)
            await page.evaluate("document.querySelector('[data-role=time]').value = '0.8'")
            await page.click("[data-role=add-key]")
            await page.wait_for("document.querySelectorAll('#keyframes li').length == 2")
            await page.click("[data-role=solve-path]")
            path = await page.wait_for("window.gplvmPose.path")
            await page.click("[data-role=play]")
            await page.wait_for("window.gplvmPose.exportUrl")
            bvh = await page.evaluate("fetch(window.gplvmPose.exportUrl).then(r => r.text())")
            await asyncio.sleep(0.3)  # a few frames of playback
            return path, bvh, page.console_errors

    with PoseProcess("--model", str(model_path), "--no-budget") as server:
        path, bvh, console = asyncio.run(scenario(server.url))
    assert console == []
    frames = int(np.ceil(0.8 * model.rig.fps - 1e-9)) + 1  # the keys' 0.8 s at the model's rate (the file's, 60 Hz)
    assert path["effectors"] == ["right_hand"] and len(path["times"]) == frames and frames > 21
    ref = IKSolver(model, skeleton, ("right_hand",)).solve_trajectory(np.array(path["targets"]))
    np.testing.assert_allclose(path["y"], ref.Y, rtol=0, atol=1e-9)
    (tmp_path / "p.bvh").write_text(bvh)
    back = gplvm_ik.load_bvh(tmp_path / "p.bvh")
    assert back.num_frames == frames and back.fps == pytest.approx(model.rig.fps, rel=1e-6)


class _OtherSite(http.server.BaseHTTPRequestHandler):
    """Another web site on this machine whose page tries to drive the pose server."""
    target = ""

    def do_GET(self):
        body = (f"""<html><body><script>
        window.result = null;
        const ws = new WebSocket("{self.target}");
        ws.onmessage = function (e) {{ window.result = "message: " + e.data.slice(0, 40); }};
        ws.onopen = function () {{ ws.send(JSON.stringify({{type: "home"}})); }};
        ws.onclose = function () {{ if (!window.result) window.result = "refused"; }};
        </script></body></html>""").encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


@needs_browser
@needs_aiohttp
def test_a_cross_origin_page_cannot_connect(synthetic, tmp_path):
    model_path, _ = _save(synthetic, tmp_path)
    with PoseProcess("--model", str(model_path)) as server:
        _OtherSite.target = server.url.replace("http://", "ws://") + "ws"
        other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _OtherSite)
        threading.Thread(target=other.serve_forever, daemon=True).start()

        async def scenario():
            async with Browser(tmp_path / "profile") as b:
                page = await b.page(f"http://127.0.0.1:{other.server_address[1]}/")
                return await page.wait_for("window.result")
        try:
            result = asyncio.run(scenario())
        finally:
            other.shutdown()
            other.server_close()
        log = server.log()
    assert result == "refused"
    assert f"Origin 'http://127.0.0.1:{other.server_address[1]}' is not this server's" in log


@needs_aiohttp
def test_pose_trains_a_model_first_with_train_and_warns_off_loopback(tmp_path):
    if not RIG.is_file():
        pytest.skip(f"no {RIG} (the shared CMU data)")
    with PoseProcess("--train", str(RIG), "--max-iters", "20", "--max-train-frames", "80", "--host", "0.0.0.0") as s:
        async def ask():
            async with aiohttp.ClientSession() as http:
                async with http.ws_connect(s.url + "ws") as ws:
                    return json.loads((await ws.receive()).data)
        init = asyncio.run(ask())
        log = s.log()
    assert init["effectors"] == ["right_hand", "left_hand", "head"] and init["model"]["N"] == 80
    assert "training on 80 frames" in log and "warning: serving on 0.0.0.0" in log


@needs_aiohttp
def test_pose_refuses_both_a_model_and_training_files(tmp_path):
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "pose", "--model", "m.gplvm", "--train", "a.bvh"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "give --model (with --skeleton) or --train, not both" in r.stderr


@needs_aiohttp
def test_ctrl_c_stops_the_server_with_a_page_still_connected(synthetic, tmp_path):
    model_path, _ = _save(synthetic, tmp_path)
    server = PoseProcess("--model", str(model_path))

    async def scenario():
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(server.url + "ws") as ws:
                assert json.loads((await ws.receive()).data)["type"] == "init"
                await asyncio.get_running_loop().run_in_executor(None, server.close)  # SIGINT, then wait
                msg = await ws.receive()
                while msg.type == aiohttp.WSMsgType.TEXT:  # the home pose, then the close
                    msg = await ws.receive()
                return msg.type, msg.data  # a CLOSE message's data: its code
    kind, code = asyncio.run(scenario())
    assert server.proc.returncode == 0, server.log()  # stopped by itself, not killed after the wait
    assert kind == aiohttp.WSMsgType.CLOSE and code == aiohttp.WSCloseCode.GOING_AWAY
    assert "gplvm-ik pose: stopped" in server.log()


def _raw_websocket(url: str) -> socket.socket:
    """A WebSocket opened by hand (the handshake, then the init message read
    and left unanswered): a page that stops reading, as a frozen tab does."""
    host, port = url.split("//")[1].rstrip("/").split(":")
    sock = socket.create_connection((host, int(port)), timeout=10)
    sock.sendall((f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nOrigin: http://{host}:{port}\r\n"
                  "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                  "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n").encode())
    assert b"101" in sock.recv(200)
    return sock


def _frame(text: str) -> bytes:
    """One masked WebSocket text frame (a client's, RFC 6455 section 5.2)."""
    data, key = text.encode(), b"\x01\x02\x03\x04"
    size = bytes([0x80 | len(data)]) if len(data) < 126 else bytes([0x80 | 126]) + struct.pack("!H", len(data))
    head = bytes([0x81]) + size
    return head + key + bytes(b ^ key[i % 4] for i, b in enumerate(data))


@needs_aiohttp
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_a_stop_with_a_busy_page_and_a_frozen_one_ends_cleanly(synthetic, tmp_path, signal_name):
    """Stopped while one page waits for a long path and another has stopped
    reading: the server closes both, exits 0 and says it stopped."""
    import signal
    model_path, _ = _save(synthetic, tmp_path)
    server = PoseProcess("--model", str(model_path), "--no-budget")
    frozen = _raw_websocket(server.url)

    async def scenario():
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(server.url + "ws") as ws:
                assert json.loads((await ws.receive()).data)["type"] == "init"
                for i in range(40):
                    await ws.send_str(json.dumps({"type": "drag", "effector": "right_hand", "seq": i,
                                                  "target": [0.3 + 0.01 * i, 1.2, 0.2]}))
                server.proc.send_signal(getattr(signal, signal_name))
                msg = await ws.receive()
                while msg.type == aiohttp.WSMsgType.TEXT:
                    msg = await ws.receive()
                return msg.type
    try:
        kind = asyncio.run(scenario())
        server.proc.wait(20)
    finally:
        frozen.close()
        server.close()
    assert server.proc.returncode == 0, server.log()
    assert kind in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED), kind
    assert "gplvm-ik pose: stopped" in server.log() and "Traceback" not in server.log(), server.log()


@needs_aiohttp
def test_a_page_that_goes_away_mid_answer_is_one_quiet_line(synthetic, tmp_path):
    model_path, _ = _save(synthetic, tmp_path)
    with PoseProcess("--model", str(model_path), "--no-budget") as server:
        for pause in (0.0, 0.05):  # gone before any answer, and between answers
            sock = _raw_websocket(server.url)
            for i in range(30):
                sock.sendall(_frame(json.dumps({"type": "drag", "effector": "right_hand", "seq": i,
                                                "target": [0.3 + 0.01 * i, 1.2, 0.2]})))
            time.sleep(pause)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            sock.close()  # a reset, no close frame: a tab killed

        async def scenario():  # the server still answers a new page
            async with aiohttp.ClientSession() as http:
                async with http.ws_connect(server.url + "ws") as ws:
                    return json.loads((await ws.receive()).data)["type"]
        assert asyncio.run(scenario()) == "init"
        deadline = time.monotonic() + 10
        while server.log().count("disconnected") < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
    log = server.log()
    assert log.count("disconnected") == 3, log  # the two killed pages and the one that closed
    assert "Traceback" not in log and "Error handling request" not in log, log
    assert all(line.startswith("gplvm-ik pose:") for line in log.splitlines()), log


# -- the style blend: two models and the page's slider -----------------------------------

@pytest.fixture(scope="module")
def pair(synthetic):
    """``synthetic``'s model and a second one of the same rig: another
    catcher (seed 4), q = 3; and the skeleton."""
    model_a, skeleton = synthetic
    d = datasets.synthetic_catches(n_trials=3, seed=4)
    model_b = gplvm_ik.ScaledGPLVM(3).fit(d.poses, max_iters=100, seed=0, progress=False)
    return model_a, model_b, skeleton


def _posed(shared: PoseModel, messages):
    """A session's answers: the home pose, then each message's."""
    s = PoseSession(shared)
    out = _solve_all(s)
    for m in messages:
        s.handle(json.dumps(m))
        out += _solve_all(s)
    return s, out


def _reach(skeleton, model):
    """Two drags of the right hand away from the home pose, then its pin there."""
    hand = skeleton.effector_positions(IKSolver(model, skeleton).start()[1], "right_hand")
    t1, t2 = hand + [0.08, 0.05, -0.04], hand + [0.15, 0.1, -0.05]
    return [{"type": "drag", "effector": "right_hand", "target": t1.tolist(), "seq": 0},
            {"type": "drag", "effector": "right_hand", "target": t2.tolist(), "seq": 1},
            {"type": "pin", "effector": "right_hand", "pinned": True, "target": t2.tolist(), "seq": 2},
            {"type": "release", "effector": "right_hand", "seq": 3}], t2


def test_a_blend_at_s_0_or_1_poses_exactly_as_that_model_alone(pair):
    model_a, model_b, sk = pair
    messages, _ = _reach(sk, model_a)
    ends = []
    for s, alone in ((0.0, model_a), (1.0, model_b)):
        shared = PoseModel([model_a, model_b], sk, blend=s)
        assert shared.init_message()["blend"]["s"] == s
        _, blended = _posed(shared, messages)
        _, single = _posed(PoseModel(alone, sk), messages)
        assert PoseModel(alone, sk).init_message()["blend"] is None
        assert [p["seq"] for p in blended] == [p["seq"] for p in single] and len(blended) >= 4
        for p, q in zip(blended, single):
            assert p["blend"] == s and q["blend"] is None and p["status"] == q["status"]
            np.testing.assert_allclose(p["y"], q["y"], rtol=0, atol=1e-8)
            np.testing.assert_allclose(p["x"], q["x"], rtol=0, atol=1e-8)
            assert p["view"] == (0 if s == 0.0 else 1) and p["view_x"] == p["x"]
            assert p["sigma2"] == pytest.approx(q["sigma2"], rel=1e-8)
        ends.append(np.array(blended[-1]["y"]))
    assert np.max(np.abs(ends[0] - ends[1])) > 1e-3  # two styles: the same goals, other poses


def test_moving_the_blend_re_solves_the_goals_from_the_pose_shown(pair):
    """s = 0 -> 1 -> 0.5 in one session: each answer is IKSolver's at that
    s for the same pin, warm-started from the pose shown, each model's part
    of x carried where the new layout has it (a model coming in at weight
    > 0 starts from its home part), and the answer at s = 1 is model B's."""
    model_a, model_b, sk = pair
    shared = PoseModel([model_a, model_b], sk, blend=0.0, names=("a.gplvm", "b.gplvm"))
    assert shared.init_message()["blend"]["names"] == ["a.gplvm", "b.gplvm"]
    messages, target = _reach(sk, model_a)
    s, poses = _posed(shared, messages)
    before = poses[-1]
    assert s.handle(json.dumps({"type": "blend", "s": 1, "seq": 4})) == []
    (at_b,) = _solve_all(s)
    assert at_b["seq"] == 4 and at_b["blend"] == 1.0 and at_b["view"] == 1
    assert at_b["start"]["y"] == before["y"]  # the warm start: the pose shown
    home_b = IKSolver(model_b, sk).home
    np.testing.assert_array_equal(at_b["start"]["x"], home_b)  # B had no part of x at s = 0
    alone = IKSolver(model_b, sk, ("right_hand",), restarts=shared.restarts).stream(
        np.array(at_b["start"]["x"]), np.array(at_b["start"]["y"])).step(target)
    np.testing.assert_allclose(at_b["y"], alone.y, rtol=0, atol=1e-8)
    assert np.max(np.abs(np.array(at_b["y"]) - before["y"])) > 1e-3
    s.handle(json.dumps({"type": "blend", "s": 0.5, "seq": 5}))
    (mid,) = _solve_all(s)
    qa, qb = model_a.latent_dim, model_b.latent_dim
    assert len(mid["x"]) == qa + qb and mid["view"] == 0 and mid["view_x"] == mid["x"][:qa]
    np.testing.assert_array_equal(mid["start"]["x"][qa:], at_b["x"])  # B's part carried over
    np.testing.assert_array_equal(mid["start"]["x"][:qa], IKSolver(model_a, sk).home)
    for p in (at_b, mid):  # the pin held
        hand = sk.effector_positions(np.array(p["y"]), "right_hand")
        assert np.linalg.norm(hand - target) * shared.mm_per_unit < 1e-3
    _replay(shared, poses + [at_b, mid])
    # With nothing pinned the blend moves the home pose.
    s.handle(json.dumps({"type": "home", "seq": 6}))
    s.handle(json.dumps({"type": "blend", "s": 1.0, "seq": 7}))
    (home,) = _solve_all(s)
    assert home["status"] == "home" and home["seq"] == 7
    np.testing.assert_allclose(home["y"], IKSolver(model_b, sk).start()[1], rtol=0, atol=1e-12)


def test_a_path_is_solved_at_the_s_it_was_asked_at(pair):
    model_a, model_b, sk = pair
    shared = PoseModel([model_a, model_b], sk, blend=0.3)
    messages, target = _reach(sk, model_a)
    s, _ = _posed(shared, messages[2:3])
    s.handle(json.dumps({"type": "keyframe", "time": 0}))
    s.handle(json.dumps({"type": "pin", "effector": "right_hand", "pinned": True,
                         "target": (target + [0.05, -0.05, 0.0]).tolist()}))
    s.handle(json.dumps({"type": "keyframe", "time": 0.4}))
    s.handle(json.dumps({"type": "path"}))
    s.handle(json.dumps({"type": "blend", "s": 0.9}))  # after the path was asked for
    replies = _solve_all(s)
    path = next(r for r in replies if r["type"] == "path")
    assert path["blend"] == 0.3 and path["view"] == 0
    ref = IKSolver([model_a, model_b], sk, ("right_hand",), blend=0.3).solve_trajectory(np.array(path["targets"]))
    np.testing.assert_allclose(path["y"], ref.Y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(path["view_x"], ref.X[:, :model_a.latent_dim], rtol=0, atol=1e-9)
    np.testing.assert_allclose(path["sigma2"], model_a.predict(ref.X[:, :model_a.latent_dim])[1], rtol=1e-12)
    assert replies[-1]["type"] == "pose" and replies[-1]["blend"] == 0.9


def test_a_slider_s_many_stops_keep_a_bounded_number_of_solvers(pair):
    from gplvm_ik.pose.session import MAX_SOLVERS
    model_a, model_b, sk = pair
    shared = PoseModel([model_a, model_b], sk)
    messages, _ = _reach(sk, model_a)
    s, _ = _posed(shared, messages[2:3])
    for i in range(MAX_SOLVERS + 6):
        s.handle(json.dumps({"type": "blend", "s": i / 100, "seq": 10 + i}))
        assert _solve_all(s)[0]["blend"] == i / 100
    assert len(shared._solvers) == MAX_SOLVERS


def test_blend_models_and_weights_are_checked(pair):
    model_a, model_b, sk = pair
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        PoseModel([model_a, model_b], sk, blend=1.5)
    with pytest.raises(ValueError, match="finite"):
        PoseModel([model_a, model_b], sk, blend=float("nan"))
    with pytest.raises(ValueError, match="needs two models"):
        PoseModel(model_a, sk, blend=0.5)
    with pytest.raises(ValueError, match="one model, or two"):
        PoseModel([model_a, model_b, model_a], sk)
    with pytest.raises(ValueError, match="name the two models"):
        PoseModel([model_a, model_b], sk, names=("a.gplvm",))


BAD_BLENDS = [
    ('{"type": "blend", "s": NaN, "seq": 1}', "NaN is not a number JSON allows"),
    ('{"type": "blend", "s": 2.0, "seq": 1}', r"s must be in \[0, 1\] \(the second model's weight\); got 2"),
    ('{"type": "blend", "s": -0.1}', r"s must be in \[0, 1\]"),
    ('{"type": "blend", "s": "0.5"}', "s must be a number; got str"),
    ('{"type": "blend", "s": true}', "s must be a number; got bool"),
    ('{"type": "blend", "s": null}', "s must be a number; got NoneType"),
    ('{"type": "blend", "s": [0.5]}', "s must be a number; got list"),
    ('{"type": "blend", "s": 1e400}', "s must be finite"),
    ('{"type": "blend"}', "'blend' needs 's'"),
    ('{"type": "blend", "s": 0.5, "weight": 0.5}', "'blend' takes no field 'weight'"),
]


@needs_aiohttp
def test_a_bad_blend_message_gets_an_error_reply_and_the_server_answers_the_next(server, pair):
    model_a, model_b, _ = pair

    async def scenario():
        r = await server(model=[model_a, model_b], blend=0.25, names=("a.gplvm", "b.gplvm"))
        one = await server()
        try:
            async with aiohttp.ClientSession() as http:
                async with http.ws_connect(r.url + "ws") as ws:
                    init = json.loads((await ws.receive()).data)
                    assert init["blend"]["s"] == 0.25 and init["blend"]["names"] == ["a.gplvm", "b.gplvm"]
                    assert [m["q"] for m in init["blend"]["models"]] == [2, 3]
                    assert len(init["blend"]["latents"]) == 2 and init["latent"] == init["blend"]["latents"][0]
                    home = json.loads((await ws.receive()).data)
                    assert home["type"] == "pose" and home["blend"] == 0.25
                    for i, (text, why) in enumerate(BAD_BLENDS):
                        await ws.send_str(text)
                        reply = json.loads((await ws.receive()).data)
                        assert reply["type"] == "error", (text, reply)
                        assert re.search(why, reply["message"]), (text, reply["message"])
                        # ... and it keeps serving: a good one is answered with the pose at that s.
                        await ws.send_str(json.dumps({"type": "blend", "s": i / 10, "seq": i}))
                        pose = json.loads((await ws.receive()).data)
                        assert pose["type"] == "pose" and pose["seq"] == i and pose["blend"] == i / 10
            async with aiohttp.ClientSession() as http:  # one model: nothing to blend
                async with http.ws_connect(one.url + "ws") as ws:
                    assert json.loads((await ws.receive()).data)["blend"] is None
                    assert json.loads((await ws.receive()).data)["blend"] is None
                    await ws.send_str(json.dumps({"type": "blend", "s": 0.5}))
                    reply = json.loads((await ws.receive()).data)
                    assert reply["type"] == "error" and "one model" in reply["message"]
        finally:
            await r.runner.cleanup()
            await one.runner.cleanup()
    asyncio.run(scenario())


@pytest.fixture(scope="module")
def catch_blend_file(catch_files, tmp_path_factory):
    """A second model of the catch rig, b.gplvm: trained on the other catch
    files with q = 3 (its skeleton beside it)."""
    from gplvm_ik.cli import main
    path = tmp_path_factory.mktemp("blend") / "b.gplvm"
    assert main(["train", "--bvh", *map(str, catch_files[1:]), "--latent-dim", "3", "--out", str(path),
                 "--max-iters", "30", "--quiet"]) == 0
    return path


_SLIDER = ("(function () { const box = document.querySelector('[data-role=blend-box]'), "
           "r = document.querySelector('[data-role=blend]'), b = r.getBoundingClientRect(); "
           "return {hidden: box.hidden, shown: box.getBoundingClientRect().height > 0, value: r.value, "
           "labels: [document.querySelector('[data-role=blend-a]').textContent, "
           "document.querySelector('[data-role=blend-b]').textContent], "
           "left: b.left, right: b.right, y: b.top + b.height / 2}; })()")


@needs_browser
@needs_aiohttp
def test_the_page_has_a_blend_slider_with_two_models_that_reposes_the_character(catch_model_file, catch_blend_file,
                                                                                tmp_path):
    model_a, model_b = (gplvm_ik.ScaledGPLVM.load(p) for p in (catch_model_file, catch_blend_file))
    skeleton = gplvm_ik.Skeleton.load(catch_model_file.with_suffix(".skel"))
    shared = PoseModel([model_a, model_b], skeleton)

    async def two(url):
        async with Browser(tmp_path / "profile") as b:
            page = await b.page(url)
            await page.wait_for("window.gplvmPose.ready")
            slider = await page.evaluate(_SLIDER)
            h = await page.evaluate("window.gplvmPose.handles()")
            await page.drag(_path_from(h["right_hand"], 50, -30, 12))
            await _settle(page)
            await page.click("input[data-effector='right_hand']")  # pin it where it was dragged
            await _settle(page)
            pinned = len(await page.evaluate("window.gplvmPose.log"))
            # Real mouse drags of the slider's thumb: from where s = 0.4 puts it to the right end, then the left.
            mid, y = slider["left"] + 0.4 * (slider["right"] - slider["left"]), slider["y"]
            await page.drag([(mid + (slider["right"] + 5 - mid) * i / 10, y) for i in range(11)])
            await _settle(page)
            at_right = await page.evaluate("[document.querySelector('[data-role=blend]').value, "
                                           "window.gplvmPose.log.length]")
            end = slider["right"] - 4  # on the thumb, now at the right end
            await page.drag([(end - (end - slider["left"] + 5) * i / 10, y) for i in range(11)])
            await _settle(page)
            at_left = await page.evaluate("document.querySelector('[data-role=blend]').value")
            readout = await page.evaluate("document.querySelector('[data-role=blend-readout]').textContent")
            await page.screenshot(tmp_path / "blend.png")
            log = await page.evaluate("window.gplvmPose.log")
            errors = await page.evaluate("window.gplvmPose.errors")
            return slider, pinned, at_right, at_left, readout, log, errors, page.console_errors

    async def one(url):
        async with Browser(tmp_path / "profile-one") as b:
            page = await b.page(url)
            await page.wait_for("window.gplvmPose.ready")
            return await page.evaluate(_SLIDER), await page.evaluate("window.gplvmPose.log[0].blend")

    with PoseProcess("--model", str(catch_model_file), "--blend-model", str(catch_blend_file), "--blend", "0.4",
                     "--no-budget") as server:
        slider, pinned, at_right, at_left, readout, log, errors, console = asyncio.run(two(server.url))
    assert errors == [] and console == [], (errors, console)
    assert slider["shown"] and not slider["hidden"] and slider["value"] == "0.4"
    assert slider["labels"] == ["m.gplvm", "b.gplvm"]
    assert at_right[0] == "1" and at_left == "0" and readout.startswith("s = 0.00: m.gplvm weighted 1.00")
    before, moved = log[pinned - 1], log[pinned:]
    assert before["blend"] == 0.4 and {p["blend"] for p in moved} >= {1.0, 0.0}
    assert log[at_right[1] - 1]["blend"] == 1.0 and log[-1]["blend"] == 0.0
    # The pose changed with the slider, the pinned hand stayed on its target.
    assert np.max(np.abs(np.array(log[at_right[1] - 1]["y"]) - before["y"])) > 1e-3
    assert all(p["solved"]["targets"] == before["solved"]["targets"] for p in moved)
    assert {p["view"] for p in moved} == {0, 1}
    _replay(shared, log)  # and every pose drawn is IKSolver's at its s
    with PoseProcess("--model", str(catch_model_file), "--no-budget") as server:
        slider, blend = asyncio.run(one(server.url))
    assert slider["hidden"] and not slider["shown"] and blend is None


@needs_aiohttp
def test_pose_blend_model_needs_a_saved_model_and_an_s_in_0_1(catch_model_file, catch_blend_file, tmp_path):
    def pose(*args):
        r = subprocess.run([sys.executable, "-m", "gplvm_ik", "pose", *args], capture_output=True, text=True,
                           cwd=tmp_path)
        return r.returncode, r.stderr.strip()
    code, err = pose("--train", "a.bvh", "--blend-model", str(catch_blend_file))
    assert code == 2 and err == ("gplvm-ik pose: error: --blend-model and --blend blend two saved models: give them "
                                 "with --model A.gplvm, not --train")
    code, err = pose("--model", str(catch_model_file), "--blend", "0.3")  # no second model: not silently one
    assert code == 2 and "--blend S weighs a second model: give it with --blend-model FILE" in err
    code, err = pose("--model", str(catch_model_file), "--blend-model", str(catch_blend_file), "--blend", "1.5")
    assert code == 2 and "--blend must be in [0, 1]" in err
    code, err = pose("--model", str(catch_model_file), "--blend-model", "missing.gplvm")
    assert code == 2 and "no such file: missing.gplvm" in err

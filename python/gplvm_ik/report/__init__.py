"""The demo's report: one self-contained HTML page (``report.html``) with an
animated 3D pose viewer, the results table and the figures.

The page is ``template.html`` with its scripts inlined (``scene.js``: the
camera, orbit, zoom and stick figures, shared with the posing page of
``gplvm_ik.pose``; ``viewer.js``: the playback), the motions embedded as JSON
and the figures as data URIs, so it loads nothing from anywhere: it works
opened from disk or from a CI artefact.
"""

from __future__ import annotations

import base64
import html
import json
import os
import pathlib
import string
from typing import Mapping, Optional, Sequence

import numpy as np

from gplvm_ik import evaluation
from gplvm_ik.skeleton import Skeleton

_HERE = pathlib.Path(__file__).resolve().parent
# Figure colours: truth first, then one per method.
COLOURS = ("#444444", "#1f5fbf", "#2a9a3a", "#9a3ab0", "#c07a10", "#10909a")
METHOD_NAMES = {"sgplvm": "scaled GPLVM IK", "dls": "DLS, no prior"}


def _rounded(a: np.ndarray, digits: int = 5) -> list:
    return np.round(np.asarray(a, float), digits).tolist()


def trajectory_view(label: str, skeleton: Skeleton, fps: float, targets, figures: Mapping[str, np.ndarray],
                    truth: Optional[str] = "truth", ball=None) -> dict:
    """The viewer's record of one trajectory: each figure's poses [T, D]
    (``figures``: name -> poses, truth first) as joint positions, the hand
    targets [T, 3] and optionally the ball [T, 3]. With ``truth`` naming one
    of the figures, the others carry their per-frame pose error against it."""
    targets = np.asarray(targets, float)
    T = len(targets)
    reference = figures.get(truth) if truth else None
    positions = {}
    for name, Y in figures.items():
        Y = np.asarray(Y, float)
        if len(Y) != T:
            raise ValueError(f"figure '{name}' has {len(Y)} frames; the targets have {T}")
        positions[name] = skeleton.joint_positions(Y)
    size = max((float(np.ptp(P.reshape(-1, 3), axis=0).max()) for P in positions.values()), default=1.0)
    digits = max(3, int(5 - np.floor(np.log10(size + 1e-300))))  # about 1e-5 of the body's size
    out = []
    for i, (name, Y) in enumerate(figures.items()):
        err = None
        if reference is not None and name != truth:
            err = _rounded(evaluation.pose_errors_deg(skeleton, np.asarray(Y, float), reference), 2)
        out.append({"name": name, "colour": COLOURS[i % len(COLOURS)], "joints": _rounded(positions[name], digits),
                    "pose_err_deg": err})
    return {"label": label, "fps": float(fps), "parents": [int(p) for p in skeleton.parents],
            "targets": _rounded(targets, digits), "ball": None if ball is None else _rounded(ball, digits),
            "figures": out}


def script(name: str) -> str:
    """The text of one of the pages' scripts (``scene.js``, ``viewer.js``)."""
    return (_HERE / name).read_text(encoding="utf-8")


def _data_uri(path) -> str:
    return "data:image/png;base64," + base64.b64encode(pathlib.Path(path).read_bytes()).decode("ascii")


def _rows(metrics: dict) -> str:
    rows = []
    for r in metrics["results"].values():
        for method, m in r.items():
            if method == "label":
                continue
            jump = "-" if m["latent_jump_ratio"] is None else f"{m['latent_jump_ratio']:.3g}"
            rows.append(f"<tr><td>{html.escape(r['label'])}</td><td>{html.escape(METHOD_NAMES.get(method, method))}"
                        f"</td><td>{m['hand_err_mm']['mean']:.3g} / {m['hand_err_mm']['max']:.3g}</td>"
                        f"<td>{m['pose_err_deg']['mean']:.3g} / {m['pose_err_deg']['max']:.3g}</td>"
                        f"<td>{jump}</td><td>{m['ms_per_frame']['median']:.3g}</td>"
                        f"<td>{m['converged_fraction']:.2f}</td></tr>")
    return "\n".join(rows)


def _jump_note(metrics: dict) -> str:
    """What the table's latent jump ratio means, with the training paths' own as the yardstick."""
    note = ("Latent jump ratio: the largest step |x<sub>t</sub> &minus; x<sub>t&minus;1</sub>| of the solved latent "
            "path, in units of the median step within the training paths.")
    own = metrics.get("train_jump_ratio")
    if own is None:
        return note + " Large values: the path jumps around the latent space, the paper's failure on new trajectories."
    return note + (f" The training paths' own largest step is {own:.3g} of their median step: a ratio near that "
                   "moves as the data moves; one far above it jumps around the latent space (the paper's failure "
                   "on new trajectories).")


def _figures(figures: Sequence[tuple]) -> str:
    parts = []
    for number, (path, title, caption) in enumerate(figures, start=1):
        if not os.path.isfile(path):
            continue
        parts.append(f"<h2>Figure {number}: {html.escape(title)}</h2>"
                     f'<img src="{_data_uri(path)}" alt="{html.escape(title)}">')
        if caption:
            parts.append(f"<p>{html.escape(caption)}</p>")
    return "\n".join(parts)


def render(metrics: dict, what: str, trajectories: Sequence[dict], figures: Sequence[tuple] = (),
           up: str = "y") -> str:
    """The page as text. ``figures``: (PNG path, title, caption) in order."""
    data = json.dumps({"up": up, "trajectories": list(trajectories)}, separators=(",", ":"))
    template = string.Template((_HERE / "template.html").read_text(encoding="utf-8"))
    return template.substitute(
        latent_dim=metrics["latent_dim"], train_frames=metrics["train_frames"], what=html.escape(what),
        train_seconds=f"{metrics['train_seconds']:.1f}", rows=_rows(metrics), jump_note=_jump_note(metrics),
        figures=_figures(figures),
        viewer_data=data.replace("</", "<\\/"),  # no "</script>" inside the JSON
        viewer_script=script("scene.js") + "\n" + script("viewer.js"))


def write_report(path, metrics: dict, what: str, trajectories: Sequence[dict], figures: Sequence[tuple] = (),
                 up: str = "y") -> None:
    """Write ``render(...)`` to ``path`` (atomically)."""
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(render(metrics, what, trajectories, figures, up), encoding="utf-8")
    os.replace(tmp, path)


__all__ = ["trajectory_view", "render", "write_report", "script"]

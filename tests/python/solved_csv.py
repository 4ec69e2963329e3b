"""Reading what ``gplvm-ik solve`` writes to STEM.csv: per frame the latent
point and the pose (numbers), then the frame's status columns (text)."""

import csv

import numpy as np

STATUS_COLUMNS = ("status", "solver_status", "goal_err_mm", "goal_effector")


def read(path):
    """(the numeric block [T, q + D], the status columns: name -> list of per-frame text)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    first = header.index("status")
    assert tuple(header[first:first + 4]) == STATUS_COLUMNS, header[first:]
    table = np.array([[float(v) for v in r[:first]] for r in body]).reshape(len(body), first)
    return table, {name: [r[k] for r in body] for k, name in enumerate(header) if k >= first}


def poses(path):
    """The numeric block [T, q + D]: latent point, then pose."""
    return read(path)[0]

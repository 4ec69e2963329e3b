"""The targets CSV of ``gplvm-ik solve --targets``: one frame per row, x, y,
z per effector, then w, x, y, z per orientation goal. A header row may name
the columns (``right_hand_x, ..., head_qw, ...``: ``Goals.columns``; with one
effector also ``x, y, z, qw, ...``), in any order; without one they are
taken in that order. Lines starting with ``#`` are comments."""

from __future__ import annotations

import csv
import io
import math
from typing import Dict, List, Optional, Tuple

import numpy as np

from gplvm_ik._names import near_matches
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.goals import Goals


def _number(text: str) -> Optional[float]:
    try:
        return float(text)
    except ValueError:
        return None


def _column_order(path: str, header: List[str], goals: Goals) -> List[int]:
    """For each of the goals' columns (in ``Goals.columns`` order), its place in ``header``."""
    names = goals.columns
    known = {n.lower(): k for k, n in enumerate(names)}
    if len(goals.effectors) == 1:  # one effector: its name may be left out (x, y, z, qw, ...)
        known.update({n.lower()[len(goals.effectors[0]) + 1:]: k for k, n in enumerate(names)})
    where: Dict[int, int] = {}
    for place, cell in enumerate(header):
        k = known.get(cell.lower())
        if k is None:
            close = near_matches(cell, names, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise CommandError(f"{path}: unknown column '{cell}' in the header{hint}; the columns for these goals "
                               f"are {', '.join(names)}")
        if k in where:
            raise CommandError(f"{path}: the header names column {names[k]} twice")
        where[k] = place
    missing = [n for k, n in enumerate(names) if k not in where]
    if missing:
        raise CommandError(f"{path}: the header has no column {', '.join(missing)} (the columns for these goals are "
                           f"{', '.join(names)})")
    return [where[k] for k in range(len(names))]


def read_targets(path: str, goals: Goals) -> Tuple[np.ndarray, Optional[Dict[str, np.ndarray]]]:
    """(targets [T, E, 3], orientation goals name -> [T, 4] or None) from
    the CSV at ``path``; CommandError naming the line and column of the
    first problem."""
    with open(path, newline="", encoding="utf-8-sig") as f:
        text = f.read()
    rows = [(number, [c.strip() for c in cells])
            for number, cells in enumerate(csv.reader(io.StringIO(text)), start=1)
            if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#")]
    names = goals.columns
    if not rows:
        raise CommandError(f"{path} has no rows of targets")
    width = len(rows[0][1])
    header = all(_number(c) is None for c in rows[0][1])  # (a row with a number in it is data)
    if header:
        order = _column_order(path, rows[0][1], goals)
        rows = rows[1:]
        if not rows:
            raise CommandError(f"{path} has a header but no rows of targets")
    elif width == len(names):
        order = list(range(width))
    else:
        raise CommandError(f"{path} must have {len(names)} columns (x, y, z per effector: "
                           f"{', '.join(goals.effectors)}" + (f"; then w, x, y, z per orientation goal: "
                                                              f"{', '.join(goals.oriented)}" if goals.oriented
                                                              else "") + f"); it has {width}")
    table = np.empty((len(rows), len(names)))
    for i, (number, cells) in enumerate(rows):
        if len(cells) != width:
            raise CommandError(f"{path} line {number}: {len(cells)} values; the "
                               + ("header names" if header else "first row has") + f" {width}")
        for k, place in enumerate(order):
            value = _number(cells[place])
            if value is None or not math.isfinite(value):
                raise CommandError(f"{path} line {number}, column {names[k]}: '{cells[place]}' is not a finite "
                                   "number")
            table[i, k] = value
    n_pos = len(goals.effectors)
    targets = table[:, :3 * n_pos].reshape(len(table), n_pos, 3)
    if not goals.oriented:
        return targets, None
    q = table[:, 3 * n_pos:].reshape(len(table), len(goals.oriented), 4)
    return targets, {name: q[:, k] for k, name in enumerate(goals.oriented)}

"""Length units of a skeleton: millimetres per file unit, inferred from the
skeleton's size when a file does not say (BVH files never do)."""

from __future__ import annotations

from typing import Dict, List, Tuple

import numpy as np

from gplvm_ik.skeleton import Skeleton

ADULT_HEIGHT_MM = 1550.0  # head to toe along the skeleton, an adult of about 1.7 m
KNOWN_UNITS = {"millimetres": 1.0, "centimetres": 10.0, "inches": 25.4, "CMU ASF units": 1000 * 2.54 / 45.0,
               "metres": 1000.0}


def infer_mm_per_unit(skeleton: Skeleton) -> Tuple[float, str]:
    """(millimetres per file unit, the unit's name) from the skeleton's size:
    the longest bone path from the head (head to toe) is taken as an adult's
    1.55 m, then snapped to a common unit (``KNOWN_UNITS``) when one is
    within 25%. ValueError for a skeleton of zero size."""
    names = [n.lower() for n in skeleton.joint_names]
    parents = skeleton.parents
    lengths = np.linalg.norm(skeleton.offsets, axis=1)
    head = next((j for j, n in enumerate(names) if n.split(":")[-1].endswith("head")), None)
    adj: Dict[int, List[Tuple[int, float]]] = {j: [] for j in range(len(names))}
    for j, p in enumerate(parents):
        if p >= 0:
            adj[j].append((p, lengths[j]))
            adj[p].append((j, lengths[j]))
    start = head if head is not None else 0
    dist = {start: 0.0}
    stack = [start]
    while stack:
        j = stack.pop()
        for k, w in adj[j]:
            if k not in dist:
                dist[k] = dist[j] + w
                stack.append(k)
    span = max(dist.values())
    if span <= 0:
        raise ValueError("cannot infer the length unit from a skeleton of zero size; pass --mm-per-unit")
    raw = ADULT_HEIGHT_MM / span
    for name, mm in KNOWN_UNITS.items():
        if abs(np.log(raw / mm)) < np.log(1.25):
            return mm, name
    return raw, "a scale inferred from the skeleton's size"

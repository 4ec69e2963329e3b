"""Deprecated: the names this module held moved to modules of their own,
and it goes away in the next release. Each name still resolves here, with a
DeprecationWarning that says where it lives now:

- ``Goals``: ``gplvm_ik.goals``
- ``METHODS``, ``MODEL_KINDS``, ``TRAIN_KINDS``, ``fit_model``, ``solve_test``:
  ``gplvm_ik.methods`` (a registry of the methods by name)
- ``test_metrics``: ``gplvm_ik.evaluation``
- ``infer_mm_per_unit``, ``ADULT_HEIGHT_MM``, ``KNOWN_UNITS``: ``gplvm_ik.units``
- ``subsample``, ``home_pose``, ``check_same_layout``: ``gplvm_ik.mocap``
- the command's own ``CommandError``, ``FileSpec``, ``parse_spec``,
  ``load_spec`` and ``parse_joints``: ``gplvm_ik.cli.errors``,
  ``gplvm_ik.cli.files`` and ``gplvm_ik.cli.options``

``Goals``, ``check_same_layout`` and ``infer_mm_per_unit`` now raise
ValueError (with the same messages) where they raised CommandError.
"""

from __future__ import annotations

import importlib
import warnings

_MOVED = {
    "Goals": "gplvm_ik.goals",
    "METHODS": "gplvm_ik.methods", "MODEL_KINDS": "gplvm_ik.methods", "TRAIN_KINDS": "gplvm_ik.methods",
    "fit_model": "gplvm_ik.methods", "solve_test": "gplvm_ik.methods",
    "test_metrics": "gplvm_ik.evaluation",
    "infer_mm_per_unit": "gplvm_ik.units", "ADULT_HEIGHT_MM": "gplvm_ik.units", "KNOWN_UNITS": "gplvm_ik.units",
    "subsample": "gplvm_ik.mocap", "home_pose": "gplvm_ik.mocap", "check_same_layout": "gplvm_ik.mocap",
    "load_bvh": "gplvm_ik.mocap",
    "CommandError": "gplvm_ik.cli.errors", "FileSpec": "gplvm_ik.cli.files", "parse_spec": "gplvm_ik.cli.files",
    "load_spec": "gplvm_ik.cli.files", "parse_joints": "gplvm_ik.cli.options",
}


def __getattr__(name: str):
    """The moved ``name`` from its new module, with a DeprecationWarning."""
    home = _MOVED.get(name)
    if home is None:
        raise AttributeError(f"module 'gplvm_ik.experiment' has no attribute '{name}'")
    warnings.warn(f"gplvm_ik.experiment is deprecated: import {name} from {home}", DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(home), name)

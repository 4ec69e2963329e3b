"""Optional dependencies (the extras of pyproject.toml), imported when a
feature first needs one: a host that only solves IK installs numpy and
scipy, nothing more."""

from __future__ import annotations

import importlib
from types import ModuleType


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the
    ``pip install 'gplvm_ik[EXTRA]'`` that brings it."""


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module`` (e.g. ``"matplotlib"``) for ``purpose`` (what needs
    it, e.g. ``"plotting"``), or raise MissingExtraError."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(f"{purpose} needs {module.split('.')[0]}, which is not installed: "
                                f"pip install 'gplvm_ik[{extra}]'") from exc

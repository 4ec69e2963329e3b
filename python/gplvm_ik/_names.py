"""Near matches for an unknown name, so that an error names the few likely
choices (``difflib``) rather than every joint of a 100-joint rig."""

from __future__ import annotations

import os
import re
from difflib import SequenceMatcher
from typing import List, Sequence


def _key(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def near_matches(name: str, choices: Sequence[str], n: int = 4, cutoff: float = 0.6) -> List[str]:
    """The (at most ``n``) ``choices`` closest to ``name``, best first: by
    difflib's ratio on lower-case letters and digits, also with the prefix
    every choice shares taken off (``CC_Base_L_Hand`` is close to
    ``lefthand``); those below ``cutoff`` are left out."""
    choices = list(dict.fromkeys(choices))
    keys = [_key(c) for c in choices]
    prefix = os.path.commonprefix(keys) if len(keys) > 1 else ""
    want = _key(name)

    def score(k: str) -> float:
        return max(SequenceMatcher(None, want, k).ratio(), SequenceMatcher(None, want, k[len(prefix):]).ratio())

    scored = sorted(((score(k), i) for i, k in enumerate(keys)), key=lambda s: (-s[0], s[1]))
    return [choices[i] for s, i in scored[:n] if s >= cutoff]


def did_you_mean(name: str, choices: Sequence[str], what: str = "names") -> str:
    """``"did you mean A or B?"`` for the near matches of ``name`` among
    ``choices``, else ``"none of its N {what} is close"``: the end of a
    one-line error."""
    close = near_matches(name, choices)
    if not close:
        return f"none of its {len(set(choices))} {what} is close"
    quoted = [f"'{c}'" for c in close]
    return "did you mean " + (quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]) + "?"

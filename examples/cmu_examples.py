"""What the CMU examples share: where the trials are, and their command
line (an output folder and a comma-separated list of names to run, checked
against the names known)."""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Callable, Iterable, List, Optional, Sequence, Tuple

CMU = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def parse_args(argv: Optional[Sequence[str]], doc: str, default_out: str, option: str, default: Iterable[str],
               known: Iterable[str], what: str) -> Optional[Tuple[pathlib.Path, List[str]]]:
    """(OUT, names) from ``[OUT] [OPTION A,B,...]``; None, with the reason on
    stderr, when the CMU trials are missing or a name is not ``known``."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("out", nargs="?", default=default_out)
    p.add_argument(option, dest="names", default=",".join(default), help=f"{what}: " + ", ".join(known))
    args = p.parse_args(argv)
    if not CMU.is_dir():
        print(f"needs the CMU trials in {CMU}", file=sys.stderr)
        return None
    names = [n for n in args.names.split(",") if n]
    unknown = [n for n in names if n not in set(known)]
    if unknown:
        print(f"unknown {what}: {', '.join(unknown)}", file=sys.stderr)
        return None
    return pathlib.Path(args.out), names


def main(argv: Optional[Sequence[str]], doc: str, default_out: str, option: str, default: Iterable[str],
         known: Iterable[str], what: str, run: Callable[[List[str], pathlib.Path], dict],
         show: Callable[[dict, List[str]], None]) -> int:
    """An example's command: ``show(run(names, OUT), names)``; exit status 2
    when ``parse_args`` refuses the command line."""
    parsed = parse_args(argv, doc, default_out, option, default, known, what)
    if parsed is None:
        return 2
    out, names = parsed
    show(run(names, out), names)
    return 0

"""The ``gplvm-ik`` command (also ``python -m gplvm_ik``): ``main`` parses
the command line, runs the subcommand and turns its errors into one line
and exit status 2 (``solve`` and ``batch`` return 3 when a frame missed a
hard goal, see ``errors``)."""

from __future__ import annotations

import sys

from gplvm_ik._extras import MissingExtraError
from gplvm_ik.cli.errors import EXIT_BAD_INPUT, CommandError
from gplvm_ik.cli.parser import build_parser


def main(argv=None) -> int:
    """Run ``gplvm-ik`` with ``argv`` (default: sys.argv[1:]); returns the exit status (0; 2: a one-line
    error; 3: solve or batch wrote everything but a frame missed a hard goal; 130: interrupted)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (CommandError, MissingExtraError, ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"gplvm-ik {args.command}: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"gplvm-ik {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

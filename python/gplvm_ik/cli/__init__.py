"""The ``gplvm-ik`` command (also ``python -m gplvm_ik``): the paper's
experiment end to end. ``gplvm-ik SUBCOMMAND --help`` describes each.

One module per subcommand (demo, train, select, solve and batch, pose,
evaluate), the options they share (``options``), the command's files
(``files``; solve's targets CSV: ``targets``), its error (``errors``), the
parser (``parser``) and ``main`` (``command``). Only these modules import ``argparse`` or ``CommandError``:
the library never depends on the command."""

from gplvm_ik.cli.command import main
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.cli.evaluate import EVALUATE_METHODS
from gplvm_ik.cli.parser import build_parser

__all__ = ["CommandError", "EVALUATE_METHODS", "build_parser", "main"]

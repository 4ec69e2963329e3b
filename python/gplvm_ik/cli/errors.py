"""The command's own error (a problem with the command line or its inputs)
and its exit statuses."""

#: Exit status of a one-line error (a bad command line or input), nothing written.
EXIT_BAD_INPUT = 2
#: Exit status of ``solve`` and ``batch`` when a frame missed a hard goal,
#: every file written with each frame's status (``--allow-missed`` exits 0).
EXIT_MISSED = 3


class CommandError(Exception):
    """A problem with the command line or its inputs: one line, exit 2."""

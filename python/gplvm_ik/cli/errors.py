"""The command's own error: a problem with the command line or its inputs."""


class CommandError(Exception):
    """A problem with the command line or its inputs: one line, exit 2."""

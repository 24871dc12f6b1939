"""The error a user's bad value raises, in any layer: the CLI prints it as one line and
exits with status 2 (other errors exit 1)."""


class UsageError(Exception):
    """A bad command-line value: reported as one line, exit status 2."""

"""Errors the command line turns into one clear line and exit code 2."""


class UsageError(Exception):
    """Bad input from the user: a file, a key, a value.  The message names what and why."""

"""The project's error types: what a user can fix (a config value, a file, an input).

Entry points print a `UserError` as one line (`HYDRA_FULL_ERROR=1` shows the trace);
anything else is a bug and keeps its traceback. Each subclasses ValueError, so callers
that caught ValueError before still do.
"""


class UserError(ValueError):
    """Bad input the user can fix; the message says what and how."""


class ConfigError(UserError):
    """A config value out of its range or inconsistent with another."""


class InputFileError(UserError):
    """A file that is missing, truncated, corrupt or of the wrong kind; names the file."""

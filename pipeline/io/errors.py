"""The one error type for bad input files and bad configuration.

A user who feeds the pipeline their own matrices, rig data or campaign data must learn from the message alone
which file, which field and what was expected; :class:`InputError` formats exactly that. Every project error
pickles with its message (``tests/test_errors.py``), so it survives a process pool (a sweep's joblib workers).
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: names the source (file or config key), the field, and what was expected vs. found."""

    def __init__(self, source: str, field: str, expected: str, found: str | None = None):
        self.source = str(source)
        self.field = field
        self.expected = expected
        self.found = found
        message = f"{self.source}: field '{field}': expected {expected}"
        if found is not None:
            message += f", found {found}"
        super().__init__(message)

    def __reduce__(self):
        # Pickle by the constructor's arguments (the default, ``args = (message,)``, cannot rebuild the error):
        # errors cross process pools (Hydra's joblib launcher, loky) with their message intact.
        return type(self), (self.source, self.field, self.expected, self.found)


class ConfigError(InputError):
    """Bad configuration value; ``source`` is the config key path (e.g. ``train.actuator_set``)."""


class MissingInputError(InputError):
    """An input file does not exist (exit status 5, like ``FileNotFoundError``; README, docs/stage_contracts.md).
    ``source`` is the missing path; ``field`` is ``(file)``; ``expected`` says what the file should have been."""

    def __init__(self, source: str, field: str = "(file)", expected: str = "an input file",
                 found: str | None = "no such file"):
        super().__init__(source, field, expected, found)

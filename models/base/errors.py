"""Errors that the command line turns into one clear line and exit code 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["ScenarioError", "DivergenceError", "check_finite"]


class ScenarioError(Exception):
    """A scenario (or a file it names) is invalid.

    Parameters
    ----------
    file
        The file at fault (the scenario YAML, or a CSV/MJCF file it names).
    key
        Dotted key path inside the scenario (``gyro.noise.noise_density_dps_rthz``), or
        ``""`` when the whole file is at fault (malformed YAML, missing file).
    message
        What is wrong and what is allowed.
    """

    def __init__(self, file: str | Path | None, key: str, message: str) -> None:
        self.file = str(file) if file is not None else "<scenario>"
        self.key = key
        self.message = message
        super().__init__(self.one_line())

    def __reduce__(self):
        # picklable across process pools / Ray (the default would call __init__(message))
        return (ScenarioError, (self.file, self.key, self.message))

    def one_line(self) -> str:
        """The single line printed by the CLI: ``FILE: KEY: MESSAGE``."""
        where = f"{self.file}: {self.key}" if self.key else self.file
        return f"{where}: {self.message}"


class DivergenceError(RuntimeError):
    """Raised by offline processing on non-finite input; carries the first bad index."""

    def __init__(self, index: int, message: str) -> None:
        self.index = index
        super().__init__(message)

    def __reduce__(self):
        return (DivergenceError, (self.index, self.args[0]))


def check_finite(xs: np.ndarray) -> None:
    """Raise :class:`DivergenceError` naming the first sample index that is not finite."""
    bad = ~np.isfinite(xs)
    if bad.any():
        idx = int(np.argmax(bad.reshape(bad.shape[0], -1).any(axis=1)))
        raise DivergenceError(idx, f"non-finite input at sample index {idx}")

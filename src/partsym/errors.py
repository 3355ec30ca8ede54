"""Exceptions raised by partsym.

Every problem with user input is raised as :class:`InputError`, which carries the
offending file and a one-line description, so that the CLI and the workflow can
report ``file: problem`` without a traceback.
"""

from __future__ import annotations

import os


class PartsymError(Exception):
    """Base class of all errors raised deliberately by partsym."""


class InputError(PartsymError):
    """A shape, point file or dataset that cannot be used.

    Parameters
    ----------
    path : str or os.PathLike or None
        The file (or directory) at fault; ``None`` for in-memory input.
    problem : str
        One line saying what is wrong, e.g. ``"mesh has zero surface area"``.
    """

    def __init__(self, path: str | os.PathLike | None, problem: str):
        self.path = None if path is None else os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)

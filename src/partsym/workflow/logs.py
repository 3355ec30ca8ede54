"""Logging of workflow jobs.

:func:`log_to_file` attaches handlers to the ``partsym`` logger, so the records of
every partsym logger (``partsym.pipeline``, ``partsym.train``, ``partsym.detect``,
...) go to stderr and to the job's Snakemake ``log:`` file, one ``time level
logger: message`` line each. Every shim in ``workflow/scripts/`` calls it first.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path


def log_to_file(path: str | os.PathLike | None, level: int = logging.INFO) -> None:
    """Send partsym's log records to ``path`` (a job's Snakemake log) as well as stderr."""
    root = logging.getLogger("partsym")
    root.setLevel(level)
    formatter = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handlers: list[logging.Handler] = [logging.StreamHandler()]
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(path, mode="w"))
    for handler in handlers:
        handler.setFormatter(formatter)
        root.addHandler(handler)

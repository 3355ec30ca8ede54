"""The failure policy of one workflow job: :func:`run_job`.

A job's ``work()`` writes its declared output atomically. When it raises an error
that belongs to the shape, the shape does not stop the dataset: the problem
becomes a failure record at the output's path, in the artefact's own format
(``record_failure``; by default :func:`partsym.io.store.write_failure`, which
picks it by extension), and one log line -- a warning that passes on an upstream
stage's message (:class:`~partsym.io.store.ShapeFailed`), an error for unusable
input (:class:`~partsym.errors.InputError`). Any other exception is a bug, not a
property of the shape: it is logged with its traceback and re-raised, so the job
(and the workflow) fails instead of recording it. The job modules of every stage
family wrap their work in it.
"""

from __future__ import annotations

import logging
import os

from partsym.errors import InputError
from partsym.io.store import ShapeFailed, write_failure

log = logging.getLogger(__name__)


def run_job(output: str | os.PathLike, what: str, work, record_failure=write_failure) -> bool:
    """Run ``work()`` (which writes ``output``); when the shape fails, record why there.

    Only :class:`~partsym.io.store.ShapeFailed` (a failed upstream artefact) and
    :class:`~partsym.errors.InputError` (unusable input) are the shape's failures:
    they are recorded and ``False`` returned. Anything else is logged with its
    traceback and re-raised.

    ``record_failure(output, message)`` writes the failure record; the default,
    :func:`~partsym.io.store.write_failure`, writes it in the artefact's own format
    (chosen by the extension of ``output``), which the artefact's reader turns
    back into :class:`~partsym.io.store.ShapeFailed`.
    """
    try:
        work()
    except ShapeFailed as upstream:
        log.warning("skipping %s: upstream stage failed: %s", what, upstream.message)
        record_failure(output, upstream.message)
        return False
    except InputError as error:
        log.error("skipping %s: %s", what, error)
        record_failure(output, str(error))
        return False
    except Exception:
        # Not the shape's fault but a bug: recording it would hide it behind a
        # "failed shape" and let later stages run on. The job fails instead, with
        # the traceback in its log.
        log.exception("%s: internal error; the job fails", what)
        raise
    return True

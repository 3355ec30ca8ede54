"""TODO module docstring.
"""

from __future__ import annotations

import logging
import os

from partsym.errors import InputError
from partsym.io.store import ShapeFailed, write_store_failure

log = logging.getLogger("partsym.pipeline")


def run_job(
    output: str | os.PathLike, what: str, work, record_failure=write_store_failure
) -> bool:
    """Run ``work()`` (which writes ``output``); on failure record the problem there instead.

    ``record_failure(output, message)`` writes the failure record in the artefact's
    own format (a Zarr store by default, ``save_cloud_failure`` for clouds).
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
    except Exception as error:  # one shape's internal error must not stop a dataset run
        log.exception("skipping %s after an internal error", what)
        record_failure(output, f"{what}: internal error {type(error).__name__}: {error}")
        return False
    return True

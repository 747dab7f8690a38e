"""Set-up shared by the workflow's script wrappers: logging to the rule's log file, threads.

A rule's ``threads`` are for its process pools only. The numerics (torch, and the BLAS behind
numpy/scipy) always run on :data:`NUMERIC_THREADS` threads: a multi-threaded GEMM or reduction
splits its sums by the thread count, so with ``threads`` results changed with ``--cores`` (and
Snakemake scales ``threads`` down to the cores given). Pinned, every output depends on the
config only. On 2 shared cores one thread was also no slower for the risk MLPs.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator
from pathlib import Path

NUMERIC_THREADS = 1


@contextlib.contextmanager
def workflow_job(log_path: str | Path, threads: int = 1) -> Iterator[logging.Logger]:
    """Log to ``log_path`` (and stderr), pin torch and BLAS to :data:`NUMERIC_THREADS` whatever
    ``threads`` (the rule's process-pool size) is; log any failure before re-raising."""
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    handlers = [logging.FileHandler(log_path, mode="w"), logging.StreamHandler(sys.stderr)]
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        handlers=handlers, force=True)
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(NUMERIC_THREADS)
    threadpool_limits(limits=NUMERIC_THREADS)  # numpy/scipy BLAS; forked pool workers inherit it
    logger = logging.getLogger("ergorl.job")
    try:
        yield logger
    except Exception:
        logger.exception("job failed")
        raise
    finally:
        for handler in handlers:
            handler.flush()

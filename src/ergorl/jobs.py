"""Set-up shared by the workflow's script wrappers: logging to the rule's log file, threads."""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def workflow_job(log_path: str | Path, threads: int = 1) -> Iterator[logging.Logger]:
    """Log to ``log_path`` (and stderr), pin torch to ``threads``; log any failure before re-raising."""
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    handlers = [logging.FileHandler(log_path, mode="w"), logging.StreamHandler(sys.stderr)]
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        handlers=handlers, force=True)
    import torch

    torch.set_num_threads(max(1, int(threads)))
    logger = logging.getLogger("ergorl.job")
    try:
        yield logger
    except Exception:
        logger.exception("job failed")
        raise
    finally:
        for handler in handlers:
            handler.flush()

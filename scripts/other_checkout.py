"""Import the ``ergorl`` package of another checkout beside this process's own (for benchmarks
that time old code against new in one run, ``--compare-src DIR``)."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager


def _is_ergorl(name: str) -> bool:
    return name == "ergorl" or name.startswith("ergorl.")


@contextmanager
def other_ergorl(src: str) -> Iterator[None]:
    """Within the block, ``import ergorl...`` imports the package under ``src``; afterwards this
    process's ``ergorl`` modules are back. Objects made inside keep the other code alive."""
    ours = {k: v for k, v in sys.modules.items() if _is_ergorl(k)}
    for k in ours:
        del sys.modules[k]
    sys.path.insert(0, src)
    try:
        yield
    finally:
        sys.path.remove(src)
        for k in [k for k in sys.modules if _is_ergorl(k)]:
            del sys.modules[k]
        sys.modules.update(ours)

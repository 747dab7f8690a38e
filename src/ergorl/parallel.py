"""One loop for per-clip work: a process pool, a progress bar, and per-item failure isolation.

The retargeting, the reference rollouts and the risk windows all do the same thing: run a
function on every clip in worker processes, show progress, and never let one bad clip kill the
run. :func:`map_isolated` is that loop. Results come back in input order, whatever the pool's
scheduling, so the outputs do not depend on the number of workers.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Generic, TypeVar

from tqdm import tqdm

log = logging.getLogger(__name__)

Item = TypeVar("Item")
Result = TypeVar("Result")


@dataclass(frozen=True)
class Failure:
    """An item whose work raised: its name and the exception, as text."""

    name: str
    reason: str


@dataclass(frozen=True)
class Mapped(Generic[Item, Result]):
    """The items that succeeded with their results (input order), and the failures."""

    done: list[tuple[Item, Result]]
    failed: list[Failure]


def map_isolated(function: Callable[[Item], Result], items: Sequence[Item], name_of: Callable[[Item], str],
                 workers: int, desc: str, unit: str = "clip") -> Mapped[Item, Result]:
    """``function(item)`` for every item in ``workers`` processes (in this process when 1), with a
    progress bar; an item that raises is logged and listed as a :class:`Failure`."""
    done: list = []
    failed: list[Failure] = []

    def collect(item, get) -> None:
        try:
            done.append((item, get()))
        except Exception as exc:  # one bad item never kills the run
            log.warning("%s of %s failed: %s: %s", desc, name_of(item), type(exc).__name__, exc)
            failed.append(Failure(name_of(item), f"{type(exc).__name__}: {exc}"))

    progress = dict(total=len(items), desc=desc, unit=unit, mininterval=2.0)
    if workers <= 1:
        for item in tqdm(items, **progress):
            collect(item, lambda item=item: function(item))
        return Mapped(done, failed)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(function, item) for item in items]
        for item, future in tqdm(zip(items, futures), **progress):
            collect(item, future.result)
    return Mapped(done, failed)

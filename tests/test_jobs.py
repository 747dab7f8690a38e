"""Workflow job set-up: the numerics' thread count does not follow the rule's threads."""

from __future__ import annotations

import logging

import torch
from threadpoolctl import threadpool_info, threadpool_limits

from ergorl.jobs import NUMERIC_THREADS, workflow_job


def test_workflow_job_pins_torch_and_blas_threads_whatever_the_rule_threads(tmp_path):
    torch_before = torch.get_num_threads()
    blas_before = threadpool_limits(limits=None)  # a no-op limiter that remembers the current limits
    root = logging.getLogger()
    handlers = list(root.handlers)
    try:
        for threads in (1, 2, 4):
            with workflow_job(tmp_path / f"job{threads}.log", threads):
                assert torch.get_num_threads() == NUMERIC_THREADS
                assert all(pool["num_threads"] == NUMERIC_THREADS for pool in threadpool_info()
                           if pool["user_api"] == "blas")
    finally:
        torch.set_num_threads(torch_before)
        blas_before.restore_original_limits()
        root.handlers[:] = handlers

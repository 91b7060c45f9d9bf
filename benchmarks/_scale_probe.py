"""Timed wrappers for ``bench_scale.py --only eval_cpu``: the CPU seconds a Ray actor spends
starting and per pose, measured inside the actor (a module of its own so Ray's worker
processes can import it; ``bench_scale`` puts this folder on their ``PYTHONPATH``)."""

from __future__ import annotations

import os
import time
from typing import Any

from geosense.eval import signs_eval as SE


class Timed:
    """``make()`` run and timed (wall, this process's CPU seconds) where the state is made."""

    def __init__(self, make: Any) -> None:
        c0, t0 = time.process_time(), time.time()
        self.state = make()
        self.made = {"pid": os.getpid(), "t0": t0, "cpu_s_before": c0,
                     "cpu_s_after": time.process_time()}  # fmt: skip


def make_timed(make: Any) -> Timed:
    return Timed(make)


def item_timed(st: Timed, item: tuple[str, int]) -> dict[str, Any]:
    """One pose, with the wall and CPU seconds (all threads of this process) it took."""
    c0, t0 = time.process_time(), time.time()
    SE._evaluate_item(st.state, item)
    return {"item": list(item), "pid": os.getpid(), "cpu_s": time.process_time() - c0,
            "wall_s": time.time() - t0, "t0": t0, "t1": time.time(), "made": st.made}  # fmt: skip

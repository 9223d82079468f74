"""Load (not a benchmark): busy processes that keep the cores loaded beside a test run,
the way `stress --cpu N` does, for the suite's run-under-load check (docs/testing.md).

    python bench/cpu_load.py --workers 2 [--duration 3600]

Each worker alternates pure-Python arithmetic and numpy work (interpreter and BLAS
time, as the suite's own processes use), until ``--duration`` or SIGINT/SIGTERM.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import signal
import time

import numpy as np


def burn(until: float) -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    a = np.random.default_rng(0).standard_normal((64, 64))
    x = 0
    while time.monotonic() < until:
        for k in range(20000):
            x = (x * 31 + k) % 1000003
        a = np.tanh(a @ a.T / 64.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=3600.0, help="s (default 3600)")
    a = ap.parse_args()
    until = time.monotonic() + a.duration
    procs = [mp.Process(target=burn, args=(until,), daemon=True) for _ in range(a.workers)]
    for p in procs:
        p.start()
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
    try:
        for p in procs:
            p.join()
    except KeyboardInterrupt:
        for p in procs:
            p.terminate()


if __name__ == "__main__":
    main()

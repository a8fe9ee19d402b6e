"""The C heap a dispersion's task runs with on a worker whose environment tuned glibc to hand
freed memory back at once (as Dask's nanny starts its workers)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from lsqi_prep.dispersions import heap

FAULTS = """
import resource, numpy as np
from lsqi_prep.dispersions.heap import reusing_heap

def faults(n=50):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        a = np.ones(1 << 17)  # 1 MiB, written
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

plain = faults()
with reusing_heap():
    with reusing_heap():  # nested: one setting
        kept = faults()
    inner_done = faults()
after = faults()
print(plain, kept, inner_done, after)
"""


@pytest.mark.skipif(heap._glibc() is None, reason="glibc's mallopt only")
def test_freed_blocks_are_reused_while_tasks_run_and_handed_back_after():
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run(
        [sys.executable, "-c", FAULTS], env=env, capture_output=True, text=True, check=True
    )
    plain, kept, inner_done, after = map(int, out.stdout.split())
    # Each 1 MiB block is mapped and faulted in anew (256 pages) under the environment's
    # setting, reused while tasks run, and the environment's setting is back afterwards.
    assert plain > 50 * 200
    assert kept < plain / 10 and inner_done < plain / 10
    assert after > plain / 2


def test_only_a_fixed_trim_threshold_is_acted_on():
    assert heap._asked({}) is None
    assert heap._asked({"MALLOC_TRIM_THRESHOLD_": "x"}) is None
    assert heap._asked({"MALLOC_TRIM_THRESHOLD_": "65536"}) == (65536, 128 * 1024)
    big = {"MALLOC_TRIM_THRESHOLD_": str(2**40), "MALLOC_MMAP_THRESHOLD_": "4096"}
    assert heap._asked(big) == (2**31 - 1, 4096)

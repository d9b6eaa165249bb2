"""Long fits release the GIL: another Python thread keeps running during them."""

import threading
import time

import numpy as np

import cml


def test_a_thread_counts_while_a_big_fit_runs():
    rng = np.random.default_rng(3)
    # 12 inputs at degree 3 (454 features), 20000 rows: about a second of Gram work.
    S = rng.normal(size=(20000, 10))
    A = rng.normal(size=(20000, 2))
    S_next = S + 0.1 * A.sum(axis=1, keepdims=True) + 0.01 * rng.normal(size=S.shape)
    count = 0
    done = threading.Event()

    def counter():
        nonlocal count
        while not done.is_set():
            count += 1
            time.sleep(0.001)

    thread = threading.Thread(target=counter)
    thread.start()
    try:
        time.sleep(0.05)
        before = count
        start = time.perf_counter()
        cml.ForwardModel(degree=3, compute_paths=False).fit(S, A, S_next)
        elapsed = time.perf_counter() - start
        during = count - before
    finally:
        done.set()
        thread.join()
    # With the GIL held the counter would stand still for the whole fit; released, it ticks
    # about once per millisecond. Require a tenth of that rate (slack for a loaded machine).
    assert elapsed > 0.05, f"the fit took {elapsed:.3f} s, too short to tell"
    assert during >= max(10, 0.1 * elapsed / 0.001), f"{during} ticks in {elapsed:.3f} s"

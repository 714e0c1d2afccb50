"""The batch call releases the GIL: another Python thread runs (and uses the same
reconstructor frame by frame) while `reconstruct_recording` computes, and two threads'
batch calls overlap in time; the answers do not depend on it."""

import threading
import time

import numpy as np

import fastrod


def long_recording(recording, arm, repeat):
    tile = lambda a: np.concatenate([a] * repeat)
    return fastrod.Recording(
        tile(recording.marker_position),
        tile(recording.marker_director),
        tile(recording.valid),
        time=np.arange(repeat * len(recording)) / 100.0,
        arm=arm,
    )


def slow_batch(model, recording):
    """A reconstructor and a recording whose batch call takes a few tenths of a second:
    FB with a fixed iteration count (no early stop) on 100 frames, one thread."""
    r = fastrod.Reconstructor(model.arm, "fb", fb_iterations=400, fb_tolerance=0.0, warm_start=False)
    return r, long_recording(recording, model.arm, 5)


def assert_same(a, b):
    for name in ("position", "director", "kappa", "nu", "J", "iterations", "flagged"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_another_thread_runs_during_the_batch_call(model, recording):
    r, rec = slow_batch(model, recording)
    t0 = time.perf_counter()
    serial = r.reconstruct_recording(rec, parallel=False)
    took = time.perf_counter() - t0
    assert took > 0.1, f"the batch took only {took:.3f} s: too short to tell"

    results, done = [], threading.Event()
    window = {}

    def work():
        window["start"] = time.perf_counter()
        results.append(r.reconstruct_recording(rec, parallel=False))
        window["end"] = time.perf_counter()
        done.set()

    x, d, v = recording.marker_position[0], recording.marker_director[0], recording.valid[0]
    worker = threading.Thread(target=work)
    worker.start()
    stamps = []
    while not done.is_set():
        # the same reconstructor, one frame at a time, while its batch call runs
        r.reconstruct(x, d, v)
        stamps.append(time.perf_counter())
    worker.join()
    during = np.array([s for s in stamps if window["start"] < s < window["end"]])
    span = window["end"] - window["start"]
    assert len(during) >= 20, f"only {len(during)} calls ran during the {span:.3f} s batch call"
    # with the GIL held the main thread would stall for the whole call
    gaps = np.diff(np.concatenate([[window["start"]], during, [window["end"]]]))
    assert gaps.max() < 0.5 * span, f"the main thread stalled {gaps.max():.3f} s of {span:.3f} s"
    assert_same(results[0], serial)


def test_two_threads_batch_calls_overlap(model, recording):
    r, rec = slow_batch(model, recording)
    serial = r.reconstruct_recording(rec, parallel=False)
    other = fastrod.Reconstructor(model.arm, "fb", fb_iterations=400, fb_tolerance=0.0, warm_start=False)
    windows, results = {}, {}
    barrier = threading.Barrier(2)

    def work(name, reconstructor):
        barrier.wait()
        start = time.perf_counter()
        results[name] = reconstructor.reconstruct_recording(rec, parallel=False)
        windows[name] = (start, time.perf_counter())

    threads = [
        threading.Thread(target=work, args=("same", r)),
        threading.Thread(target=work, args=("other", other)),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (a0, a1), (b0, b1) = windows["same"], windows["other"]
    overlap = min(a1, b1) - max(a0, b0)
    shorter = min(a1 - a0, b1 - b0)
    # with the GIL held, one call could only start when the other had returned
    assert overlap > 0.5 * shorter, f"the calls overlapped {overlap:.3f} s of {shorter:.3f} s"
    assert_same(results["same"], serial)
    assert_same(results["other"], serial)

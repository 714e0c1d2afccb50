"""One `Reconstructor.reconstruct` call from Python against the library's own per-frame
call, for BR2 `nn` and `nn+lm`, on the README's model and recording
(tests/data/br2_small.*): the Python binding's overhead per call.

    python python/bench/bench_reconstruct.py [--rounds 21] [--calls 2000]

For each solver it times, in alternating rounds on the same frames (cycled as the Rust
criterion bench `solve` cycles its held-out frames):
  rust    the library's call alone (`Reconstructor::reconstruct_arrays`, the call the
          binding makes), looped in Rust inside this process, same binary and frames;
  python  `reconstructor.reconstruct(x, d, valid)` from a Python loop (a new FrameResult
          with its NumPy arrays each call);
  out=    the same with `out=result` (the arrays reused: no allocation);
and prints the medians of wall time and of this thread's CPU time (robust to other load)
and the overhead = python − rust. Then the batch call, `reconstruct_recording`, on a
long recording (the frames tiled), per frame, against a Python loop of `reconstruct`, and
the longest another Python thread waits during it (the GIL is released). Compare `rust` with the criterion
numbers of `cargo bench -p fastrod-solve --bench solve -- 'nn/br2|nn\\+lm/br2'` (another
model of the same size). Timings depend on the machine's load: the script prints it.
"""

import argparse
import os
import pathlib
import statistics
import sys
import threading
import time

import numpy as np

import fastrod

REPO = pathlib.Path(__file__).resolve().parents[2]
# wall time, and the CPU time of this thread (which a loaded machine's preemption does not
# inflate: the figure to read when other processes share the cores)
CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=21, help="alternating rounds (median taken)")
    ap.add_argument("--calls", type=int, default=2000, help="calls per round")
    ap.add_argument("--batch-frames", type=int, default=20000, help="frames of the batch recording")
    args = ap.parse_args()

    model = fastrod.Model.load(REPO / "tests/data/br2_small.fastrod")
    rec = fastrod.Recording.load(REPO / "tests/data/br2_small_recording.npz")
    # frames with every marker seen (what `nn` serves), as contiguous per-frame arrays
    keep = [t for t in range(len(rec)) if rec.valid[t].all()]
    xs = [np.ascontiguousarray(rec.marker_position[t]) for t in keep]
    ds = [np.ascontiguousarray(rec.marker_director[t]) for t in keep]
    vs = [np.ascontiguousarray(rec.valid[t]) for t in keep]
    stack = (np.stack(xs), np.stack(ds), np.stack(vs))
    frames = len(keep)
    rounds_per_call = max(1, args.calls // frames)
    calls = rounds_per_call * frames

    print(f"fastrod {fastrod.__version__}: BR2, model {model}, {frames} frames, {calls} calls x {args.rounds} rounds")
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    print(f"{'solver':6} {'clock':5} {'rust':>11} {'python':>10} {'out=':>10} {'overhead':>10} {'overhead out=':>14}")
    for solver in ["nn", "nn+lm"]:
        r = fastrod.Reconstructor(model, solver)
        out = r.reconstruct(xs[0], ds[0], vs[0])
        times = {(k, c): [] for k in ("rust", "python", "out") for c in CLOCKS}

        def timed(kind, body):
            t = {c: f() for c, f in CLOCKS.items()}
            body()
            for c, f in CLOCKS.items():
                times[(kind, c)].append((f() - t[c]) / calls)

        def python_loop():
            for _ in range(rounds_per_call):
                for x, d, v in zip(xs, ds, vs):
                    r.reconstruct(x, d, v)

        def out_loop():
            for _ in range(rounds_per_call):
                for x, d, v in zip(xs, ds, vs):
                    r.reconstruct(x, d, v, out=out)

        for _ in range(args.rounds):
            timed("rust", lambda: r._time_library_calls(*stack, rounds_per_call))
            timed("python", python_loop)
            timed("out", out_loop)
        for c in CLOCKS:
            med = {k: statistics.median(times[(k, c)]) * 1e6 for k in ("rust", "python", "out")}
            print(
                f"{solver:6} {c:5} {med['rust']:8.2f} µs {med['python']:8.2f} µs {med['out']:8.2f} µs "
                f"{med['python'] - med['rust']:8.2f} µs {med['out'] - med['rust']:12.2f} µs"
            )
    batch(model, rec, keep, args)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


def longest_gap(call):
    """The longest a second Python thread, waking every 0.5 ms, waits while `call` runs:
    how long the call holds the GIL at a stretch (plus the machine's scheduling delays)."""
    stop = threading.Event()
    gaps = []

    def tick():
        last = time.perf_counter()
        while not stop.is_set():
            time.sleep(0.0005)
            now = time.perf_counter()
            gaps.append(now - last)
            last = now

    switch = sys.getswitchinterval()
    sys.setswitchinterval(0.001)
    th = threading.Thread(target=tick)
    th.start()
    time.sleep(0.01)
    result = call()
    stop.set()
    th.join()
    del result  # (freeing it, after the measurement: the GIL is held for that)
    sys.setswitchinterval(switch)
    return max(gaps)


def batch(model, rec, keep, args):
    """`reconstruct_recording` on a long recording (the frames tiled to --batch-frames), one
    thread: per frame, against the Python loop over `reconstruct` on the same frames."""
    reps = max(1, args.batch_frames // len(keep))
    x = np.tile(rec.marker_position[keep], (reps, 1, 1))
    d = np.tile(rec.marker_director[keep], (reps, 1, 1, 1))
    v = np.tile(rec.valid[keep], (reps, 1))
    frames = len(x)
    long = fastrod.Recording(x, d, v, time=np.arange(frames) / 100.0, arm=model.arm)
    print(f"batch: reconstruct_recording on {frames} frames (one thread) vs a Python loop of reconstruct")
    print(f"{'solver':6} {'clock':5} {'batch/frame':>12} {'loop/frame':>11} {'batch, 2 threads':>17}")
    for solver in ["nn", "nn+lm"]:
        r = fastrod.Reconstructor(model, solver)
        times = {(k, c): [] for k in ("batch", "loop", "parallel") for c in CLOCKS}

        def timed(kind, body):
            r.reset()
            t = {c: f() for c, f in CLOCKS.items()}
            body()
            for c, f in CLOCKS.items():
                times[(kind, c)].append((f() - t[c]) / frames)

        def loop():
            for t in range(frames):
                r.reconstruct(x[t], d[t], v[t])

        for _ in range(max(3, args.rounds // 3)):
            timed("batch", lambda: r.reconstruct_recording(long, parallel=False))
            timed("loop", loop)
            timed("parallel", lambda: r.reconstruct_recording(long, parallel=True))
        gaps = [longest_gap(lambda: r.reconstruct_recording(long, parallel=False)) for _ in range(3)]
        print(f"{solver:6} another Python thread waited at most {min(gaps) * 1e3:.1f} ms during the batch call (best of 3)")
        for c in CLOCKS:
            med = {k: statistics.median(times[(k, c)]) * 1e6 for k in ("batch", "loop", "parallel")}
            # the thread CPU clock does not see the worker threads of the parallel call
            par = f"{med['parallel']:11.2f} µs" if c == "wall" else f"{'–':>14}"
            print(f"{solver:6} {c:5} {med['batch']:9.2f} µs {med['loop']:8.2f} µs {par:>17}")


if __name__ == "__main__":
    main()

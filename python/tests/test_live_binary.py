"""`fastrod live --output udp://…?format=binary`, read by a decoder written here from
docs/live.md §7.2 alone (struct and NumPy, not fastrod's own decoder): two processes on
loopback (`fastrod replay` → `fastrod live`), this test the third, receiving the binary
datagrams; every number equals the live log's bit for bit."""

import re
import socket
import struct
import subprocess
import threading

import numpy as np

from conftest import MODEL, RECORDING

HEADER = struct.Struct("<4sIIIqdddddQIIIIII")


def decode(data):
    """One binary frame, as docs/live.md §7.2 lays it out."""
    (magic, version, flags, iterations, frame, time, latency, solve_latency, objective,
     error, dropped, m, nodes, voronoi, elements, p, reserved) = HEADER.unpack_from(data, 0)
    assert HEADER.size == 96
    assert magic == b"FRLB" and version == 1 and reserved == 0
    valid = np.frombuffer(data, np.uint8, m, 96).astype(bool)
    offset = 96 + -(-m // 8) * 8
    arrays = {}
    for name, rows in [("position", nodes), ("kappa", voronoi), ("nu", elements)]:
        arrays[name] = np.frombuffer(data, "<f8", 3 * rows, offset).reshape(rows, 3)
        offset += 24 * rows
    arrays["coefficients"] = np.frombuffer(data, "<f8", p, offset)
    assert offset + 8 * p == len(data)
    return dict(
        frame=frame if flags & 1 else None,
        flagged=bool(flags & 2),
        beyond_prior=bool(flags & 4),
        iterations=iterations,
        time=time,
        latency=latency,
        solve_latency=solve_latency,
        J=objective,
        error=error,
        dropped_before=dropped,
        valid=valid,
        **arrays,
    )


def same(a, b):
    """Equal, NaN where NaN."""
    return np.array_equal(a, b, equal_nan=True)


def test_binary_datagrams_decode_from_the_documented_layout(cli, tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(4.0)
    received = []

    def collect():
        try:
            while True:
                received.append(listener.recv(1 << 16))
        except socket.timeout:
            pass

    collector = threading.Thread(target=collect)
    collector.start()
    log = tmp_path / "live.npz"
    live = subprocess.Popen(
        [str(cli), "live", "--model", str(MODEL), "--input", "udp://127.0.0.1:0",
         "--output", f"udp://127.0.0.1:{listener.getsockname()[1]}?format=binary",
         "--no-filter", "--log", str(log), "--idle-exit", "1", "--max-lag-ms", "25"],
        stderr=subprocess.PIPE, text=True)
    address = None
    lines = []
    for line in live.stderr:
        lines.append(line)
        match = re.search(r"listening on (udp://[0-9.]+:[0-9]+)", line)
        if match:
            address = match.group(1)
            break
    assert address, "".join(lines)
    subprocess.run([str(cli), "replay", str(RECORDING), "--to", address, "--rate", "200"],
                   check=True, capture_output=True)
    rest = live.stderr.read()
    assert live.wait(timeout=60) == 0, rest
    collector.join()
    listener.close()

    logged = np.load(log)
    frames = len(logged["time"])
    # the recording has frames with every marker occluded: flagged, NaN answers
    assert logged["flagged"].any()
    assert frames > 0 and len(received) == frames, rest
    for k, data in enumerate(received):
        d = decode(data)
        assert d["frame"] == logged["frame"][k]
        assert d["time"] == logged["time"][k]
        # the log's arrays are component-major (T, 3, points); the datagram's point-major
        for name in ["position", "kappa", "nu"]:
            assert same(d[name], logged[name][k].T), name
        assert same(d["coefficients"], logged["coefficients"][k])
        assert same(d["J"], logged["J"][k]) and same(d["error"], logged["error"][k])
        assert d["iterations"] == logged["iterations"][k]
        assert d["flagged"] == logged["flagged"][k]
        assert np.array_equal(d["valid"], logged["valid"][k])
        assert 0 < d["solve_latency"] <= d["latency"] < 1

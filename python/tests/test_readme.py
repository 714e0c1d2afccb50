"""The README's Python example, extracted from README.md (so it cannot drift) and run as
written: its per-frame loop and its batch call give what `fastrod reconstruct` writes for
the same recording, to 1e-12; and the batch call matches the command line with every
solver."""

import re
import sys
import types

import numpy as np
import pytest

import fastrod
from conftest import DATA, MODEL, RECORDING, REPO, run_cli

TOL = 1e-12


def readme_python_block():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) == 1, "README.md should have exactly one ```python block"
    return blocks[0]


def assert_close(a, b, what, tol=TOL):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, f"{what}: shape {a.shape} vs {b.shape}"
    both_nan = np.isnan(a) & np.isnan(b)
    scale = np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    bad = ~both_nan & ~(np.abs(a - b) <= tol * scale)
    assert not bad.any(), f"{what}: max difference {np.nanmax(np.abs(a - b))}"


def cli_reconstruction(cli, tmp_path, solver, *extra):
    out = tmp_path / f"cli-{solver}.npz"
    run_cli(
        cli, "reconstruct", RECORDING, "--model", MODEL, "--solver", solver,
        "--out", out, *extra,
    )
    return np.load(out)


def test_the_readme_example_gives_what_fastrod_reconstruct_writes(cli, tmp_path, monkeypatch, capsys):
    code = readme_python_block()
    # run it as a user would, from a folder with the repository's tests/data
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "data").symlink_to(DATA)
    monkeypatch.chdir(tmp_path)
    # a stand-in module that keeps every FrameResult the example's loop gets
    results = []

    class Recorder:
        def __init__(self, *args, **kwargs):
            self._inner = fastrod.Reconstructor(*args, **kwargs)

        def reconstruct(self, *args, **kwargs):
            r = self._inner.reconstruct(*args, **kwargs)
            results.append(r)
            return r

        def __getattr__(self, name):
            return getattr(self._inner, name)

    proxy = types.ModuleType("fastrod")
    proxy.__dict__.update(fastrod.__dict__)
    proxy.Reconstructor = Recorder
    monkeypatch.setitem(sys.modules, "fastrod", proxy)
    exec(compile(code, "README.md", "exec"), {"__name__": "__main__"})
    printed = capsys.readouterr().out
    monkeypatch.undo()

    ref = cli_reconstruction(cli, tmp_path, "nn+lm")
    frames = len(ref["J"])
    assert len(results) == frames == 20
    flagged = ref["flagged"]
    assert flagged.sum() == 1  # frame 9 has no valid marker
    assert printed.count("tip at") == frames - 1
    for t, r in enumerate(results):
        what = f"frame {t}"
        assert r.flagged == bool(flagged[t]), what
        assert r.iterations == ref["iterations"][t], what
        assert_close(r.J, ref["J"][t], f"{what} J")
        assert_close(r.error, ref["error"][t], f"{what} error")
        assert_close(r.normalized_loss, ref["normalized_loss"][t], f"{what} normalized_loss")
        assert_close(r.position, ref["position"][t], f"{what} position")
        assert_close(r.director, ref["director"][t], f"{what} director")
        assert_close(r.kappa, ref["kappa"][t], f"{what} kappa")
        assert_close(r.nu, ref["nu"][t], f"{what} nu")
        assert_close(r.coefficients, ref["coefficients"][t], f"{what} coefficients")
    # the batch call's file
    ours = np.load(tmp_path / "reconstruction.npz")
    assert sorted(ours.files) == sorted(ref.files)
    for name in ref.files:
        if name in ("latency_s", "solver", "arm"):
            continue
        assert_close(ours[name], ref[name], f"reconstruction.npz `{name}`")
    assert str(ours["solver"]) == str(ref["solver"]) == "nn+lm"


@pytest.mark.parametrize("solver", ["nn", "nn+lm", "lm", "lm-full", "fb"])
def test_reconstruct_recording_matches_the_command_line(cli, tmp_path, model, recording, solver):
    extra = ("--fb-iterations", "300") if solver == "fb" else ()
    ref = cli_reconstruction(cli, tmp_path, solver, *extra)
    kwargs = {"fb_iterations": 300} if solver == "fb" else {}
    out = fastrod.Reconstructor(model, solver, **kwargs).reconstruct_recording(recording)
    assert out.solver == solver
    assert len(out) == len(ref["J"])
    np.testing.assert_array_equal(out.flagged, ref["flagged"])
    np.testing.assert_array_equal(out.iterations, ref["iterations"])
    for name in ("time", "position", "director", "kappa", "nu", "coefficients", "J", "error", "normalized_loss"):
        assert_close(getattr(out, name), ref[name], f"{solver} `{name}`")
    # and frame by frame, the one-frame call gives the same
    r = fastrod.Reconstructor(model, solver, **kwargs)
    for t in range(len(recording)):
        f = r.reconstruct(recording.marker_position[t], recording.marker_director[t], recording.valid[t])
        assert f.flagged == bool(ref["flagged"][t])
        assert_close(f.J, ref["J"][t], f"{solver} frame {t} J")
        assert_close(f.position, ref["position"][t], f"{solver} frame {t} position")

"""The estimators of docs/estimation.md from Python: the MAP refinement (``nn+map``) and the
temporal filter frame by frame (``Reconstructor(model, temporal='filter')`` with each
frame's ``time=``) give the numbers ``fastrod reconstruct`` gives; bad settings raise."""

import numpy as np
import pytest

import fastrod
from conftest import run_cli


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A small BR2 model trained by the pipeline (it stores its prior and process noise)
    and a noisy recording of its dataset."""
    d = tmp_path_factory.mktemp("estimation")
    schedule = d / "pressures.csv"
    schedule.write_text("time,bend,twist_cw,twist_ccw\n0,0,0,0\n0.3,12,0,4\n0.6,4,8,0\n")
    fastrod.simulate("br2", out=d / "dataset.npz", schedule=schedule, duration=0.6)
    basis = fastrod.reduce(d / "dataset.npz", components=2, out=d / "basis.npz")
    fastrod.sample(basis, count=600, seed=3, out=d / "training.npz")
    fastrod.train(d / "training.npz", epochs=3, learning_rate=3e-3, out=d / "model.fastrod")
    fastrod.markers(d / "dataset.npz", noise_position=0.005, noise_angle=0.01, out=d / "recording.npz")
    return d


def test_map_and_the_filter_match_the_command_line(small, cli):
    model = fastrod.Model.load(small / "model.fastrod")
    recording = fastrod.Recording.load(small / "recording.npz")
    x, d, v, t = recording.marker_position, recording.marker_director, recording.valid, recording.time
    for temporal, solver in [("none", "nn+map"), ("filter", "nn+map+filter")]:
        out = small / f"cli_{temporal}.npz"
        run_cli(cli, "reconstruct", small / "recording.npz", "--model", small / "model.fastrod",
                "--solver", "nn+map", "--temporal", temporal, "--out", out)
        ref = np.load(out)
        assert str(ref["solver"]) == solver
        r = fastrod.Reconstructor(model, "nn+map", temporal=temporal)
        assert r.solver == "nn+map"
        results = [r.reconstruct(x[k], d[k], v[k], time=t[k]) for k in range(len(t))]
        coefficients = np.array([res.coefficients for res in results])
        np.testing.assert_allclose(coefficients, ref["coefficients"], rtol=0, atol=1e-12)
        # the prior check: per frame as in the file; d² only without the filter
        beyond = np.array([res.beyond_prior for res in results])
        np.testing.assert_array_equal(beyond, ref["beyond_prior"])
        distances = np.array([res.prior_distance for res in results])
        assert np.isfinite(distances).all() == (temporal == "none")
        # the whole recording at once, as the command line
        batch = fastrod.Reconstructor(model, "nn+map", temporal=temporal).reconstruct_recording(recording)
        assert batch.solver == solver
        np.testing.assert_allclose(batch.coefficients, ref["coefficients"], rtol=0, atol=1e-12)
        # the per-frame flags of the file
        np.testing.assert_array_equal(batch.beyond_prior, ref["beyond_prior"])
        np.testing.assert_array_equal(batch.smoothed, ref["smoothed"])
    # trusted, the prior is never left
    trusted = fastrod.Reconstructor(model, "nn+map", trust_prior=True)
    assert not any(trusted.reconstruct(x[k], d[k], v[k]).beyond_prior for k in range(len(t)))
    # the filter implies nn+map; the stated noise changes the MAP answer
    assert fastrod.Reconstructor(model, temporal="filter").solver == "nn+map"
    loose = fastrod.Reconstructor(model, "nn+map", noise_position=0.05, noise_angle=0.1)
    tight = fastrod.Reconstructor(model, "nn+map")
    a = loose.reconstruct(x[3], d[3], v[3]).coefficients
    b = tight.reconstruct(x[3], d[3], v[3]).coefficients
    assert np.abs(a - b).max() > 1e-9


def test_bad_estimation_settings_raise(small):
    model = fastrod.Model.load(small / "model.fastrod")
    with pytest.raises(fastrod.FastrodError, match="needs the whole recording"):
        fastrod.Reconstructor(model, temporal="smoother")
    with pytest.raises(fastrod.FastrodError, match="unknown|none, filter"):
        fastrod.Reconstructor(model, temporal="kalman")
    with pytest.raises(fastrod.FastrodError, match="give both noise_position and noise_angle"):
        fastrod.Reconstructor(model, "nn+map", noise_position=0.01)
    with pytest.raises(fastrod.FastrodError, match="noise_position / noise_angle"):
        fastrod.Reconstructor(model, "nn+map", noise_position=-0.01, noise_angle=0.02)
    with pytest.raises(fastrod.FastrodError, match="nn\\+map"):
        fastrod.Reconstructor(model, "nn", temporal="filter")
    recording = fastrod.Recording.load(small / "recording.npz")
    r = fastrod.Reconstructor(model, temporal="filter")
    with pytest.raises(fastrod.FastrodError, match="time = NaN: a frame.s time must be finite"):
        r.reconstruct(recording.marker_position[0], recording.marker_director[0], time=float("nan"))

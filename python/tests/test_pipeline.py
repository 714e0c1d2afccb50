"""The pipeline's stages as thin calls (simulate → reduce → sample → train → markers →
reconstruct), small and fast, with a progress callback; and their files are the
command line's (readable by the other stages and by NumPy)."""

import numpy as np
import pytest

import fastrod


def test_the_pipeline_end_to_end(tmp_path):
    schedule = tmp_path / "pressures.csv"
    schedule.write_text("time,bend,twist_cw,twist_ccw\n0,0,0,0\n0.3,12,0,4\n0.6,4,8,0\n")
    calls = []
    out = fastrod.simulate(
        "br2", out=tmp_path / "dataset.npz", schedule=schedule, duration=0.6,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert out["runs"] == 1 and out["frames"] >= 15 and out["simulated_seconds"] == pytest.approx(0.6)
    assert calls and calls[-1][0] == calls[-1][1] == out["steps"]
    data = np.load(tmp_path / "dataset.npz")
    assert data["kappa"].shape == (out["frames"], 3, 99)
    # bending pressure bends the arm
    assert np.abs(data["kappa"][-1]).max() > 0.1

    # the recommended BR2 basis (as `fastrod reduce`): bend, twist and the stretch ν3, 2 each
    basis = fastrod.reduce(tmp_path / "dataset.npz", components=2, out=tmp_path / "basis.npz")
    assert basis.parameters == 8 and basis.arm.name == "br2"
    assert fastrod.Basis.load(tmp_path / "basis.npz").parameters == 8

    training = fastrod.sample(basis, count=600, seed=3, out=tmp_path / "training.npz", progress=True)
    assert len(training) == 600
    assert training.coefficients.shape == (600, 8) and training.features.shape == (600, 27)
    assert len(fastrod.TrainingSet.load(tmp_path / "training.npz")) == 600

    model = fastrod.train(tmp_path / "training.npz", epochs=3, learning_rate=3e-3, out=tmp_path / "model.fastrod")
    assert model.parameters == 8 and model.training["epochs"] == 3
    assert fastrod.Model.load(tmp_path / "model.fastrod").parameters == 8
    again = fastrod.train(training, epochs=3, learning_rate=3e-3, progress=True)
    assert again.training == model.training  # the same seed, the same run

    recording = fastrod.markers(tmp_path / "dataset.npz", noise_position=0.005, noise_angle=0.01, out=tmp_path / "recording.npz")
    assert len(recording) == out["frames"] and recording.has_truth
    result = fastrod.Reconstructor(model).reconstruct_recording(tmp_path / "recording.npz")
    assert not result.flagged.any() and np.isfinite(result.J).all()
    # refined to the optimum: far below the network's own answer on average
    nn = fastrod.Reconstructor(model, "nn").reconstruct_recording(recording)
    assert np.median(result.normalized_loss) < np.median(nn.normalized_loss)


def test_stage_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        fastrod.reduce(tmp_path / "none.npz")
    with pytest.raises(fastrod.FastrodError, match="unknown learning-rate schedule"):
        fastrod.train(tmp_path / "none.npz", lr_schedule="linear")
    with pytest.raises(FileNotFoundError):
        fastrod.train(tmp_path / "none.npz")
    with pytest.raises(fastrod.FastrodError, match="protocol"):
        fastrod.simulate("br2", protocol="nope", out=tmp_path / "d.npz")
    with pytest.raises(fastrod.FastrodError, match="every = 0"):
        fastrod.reduce(tmp_path / "none.npz", every=0)
    with pytest.raises(fastrod.FastrodError, match="noise"):
        fastrod.markers(tmp_path / "none.npz", noise_angle=-1.0)

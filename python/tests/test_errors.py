"""Bad input raises a Python exception with the library's message: FastrodError (a
ValueError) for wrong shapes, dtypes, NaN, non-orthonormal directors, a model or recording
of another arm, bad settings; FileNotFoundError for a missing file. Never a crash, never a
Rust panic (pyo3's PanicException is a BaseException, which `pytest.raises(Exception)`
would not catch)."""

import numpy as np
import pytest

import fastrod
from conftest import MODEL, RECORDING


def raises(exc, match, fn, *args, **kwargs):
    with pytest.raises(exc, match=match) as info:
        fn(*args, **kwargs)
    text = str(info.value)
    assert "panicked" not in text and "RUST_BACKTRACE" not in text, text
    return text


@pytest.fixture()
def frame(recording):
    return (
        recording.marker_position[0].copy(),
        recording.marker_director[0].copy(),
    )


@pytest.fixture()
def rec(model):
    return fastrod.Reconstructor(model)


def test_fastrod_error_is_a_value_error():
    assert issubclass(fastrod.FastrodError, ValueError)


def test_wrong_shapes(rec, frame):
    x, d = frame
    raises(fastrod.FastrodError, r"`marker_position` has shape \(2, 3\) but must be \(3, 3\)", rec.reconstruct, x[:2], d)
    raises(fastrod.FastrodError, r"`marker_position` has shape \(9,\)", rec.reconstruct, x.ravel(), d)
    raises(fastrod.FastrodError, r"`marker_director` has shape \(3, 9\)", rec.reconstruct, x, d.reshape(3, 9))
    raises(fastrod.FastrodError, r"`marker_director` has shape \(3, 3\)", rec.reconstruct, x, d[0])
    raises(fastrod.FastrodError, r"`valid` has shape \(2,\) but must be \(3,\)", rec.reconstruct, x, d, np.array([True, False]))
    raises(fastrod.FastrodError, "is not an array of numbers", rec.reconstruct, [[1, 2], [3]], d)


def test_wrong_dtypes(rec, frame):
    x, d = frame
    raises(fastrod.FastrodError, "must hold real numbers.*complex", rec.reconstruct, x.astype(complex), d)
    raises(fastrod.FastrodError, "must hold real numbers", rec.reconstruct, x > 0, d)
    raises(fastrod.FastrodError, "must hold real numbers", rec.reconstruct, np.full((3, 3), "a"), d)
    raises(fastrod.FastrodError, "must hold real numbers", rec.reconstruct, x, d.astype(object))
    raises(fastrod.FastrodError, "`valid` must be booleans", rec.reconstruct, x, d, np.ones(3))
    raises(fastrod.FastrodError, "`valid` must be booleans", rec.reconstruct, x, d, [1, 1, 1])


def test_nan_and_infinity(rec, frame):
    x, d = frame
    bad = x.copy()
    bad[1, 0] = np.nan
    # a NaN marker marked valid is refused …
    raises(fastrod.FastrodError, r"marker 1: `position` holds NaN or infinity; mark the marker invalid", rec.reconstruct, bad, d, np.ones(3, bool))
    # … and without `valid` it is occluded, as in a motion-capture export (the library's rule)
    r = rec.reconstruct(bad, d)
    assert not r.flagged and list(r.fitted) == [True, False, True]
    inf = x.copy()
    inf[2, 2] = np.inf
    raises(fastrod.FastrodError, "marker 2: `position` holds NaN or infinity", rec.reconstruct, inf, d)
    dn = d.copy()
    dn[0, 1, 1] = np.inf
    raises(fastrod.FastrodError, "marker 0: `director` holds NaN or infinity", rec.reconstruct, x, dn)


def test_directors_not_orthonormal(rec, frame):
    x, d = frame
    raises(fastrod.FastrodError, "marker 0: the director matrix is not orthonormal", rec.reconstruct, x, d * np.array([2.0, 1, 1])[None, :, None])


def test_errors_leave_the_reconstructor_usable(rec, frame):
    x, d = frame
    with pytest.raises(fastrod.FastrodError):
        rec.reconstruct(x[:1], d)
    assert not rec.reconstruct(x, d).flagged


def test_a_model_on_a_recording_of_another_arm(model, recording):
    other = model.arm.with_markers([0.1, 0.2, 0.288])
    wrong = fastrod.Recording(recording.marker_position, recording.marker_director, recording.valid, arm=other)
    raises(fastrod.FastrodError, "the recording does not fit the arm `br2`: marker 0 sits at s = 0.1", fastrod.Reconstructor(model).reconstruct_recording, wrong)
    octopus = fastrod.Arm.preset("octopus")
    raises(fastrod.FastrodError, "the recording does not fit the arm `br2`: it has 8 markers", fastrod.Reconstructor(model).reconstruct_recording,
           fastrod.Recording(np.zeros((2, 8, 3)), np.tile(np.eye(3), (2, 8, 1, 1)), arm=octopus))
    # one frame of another arm's marker count
    raises(fastrod.FastrodError, r"`marker_position` has shape \(8, 3\) but must be \(3, 3\).*`br2` \(3 markers\)",
           fastrod.Reconstructor(model).reconstruct, np.zeros((8, 3)), np.tile(np.eye(3), (8, 1, 1)))


def test_a_solver_without_its_inputs(model):
    # a basis made for another arm than the model's cannot be mixed in: the model's arm is checked
    octopus = fastrod.Arm.preset("octopus")
    raises(fastrod.FastrodError, "unknown solver `nn-lm`", fastrod.Reconstructor, model, "nn-lm")
    raises(fastrod.FastrodError, "the solver `nn` needs a trained model", fastrod.Reconstructor, octopus, "nn")
    raises(fastrod.FastrodError, "the solver `lm` needs a basis", fastrod.Reconstructor, octopus, "lm")


def test_missing_files(tmp_path):
    missing = tmp_path / "missing"
    raises(FileNotFoundError, "missing.fastrod", fastrod.Model.load, str(missing) + ".fastrod")
    raises(FileNotFoundError, "missing.npz", fastrod.Recording.load, str(missing) + ".npz")
    raises(FileNotFoundError, "missing.npz", fastrod.Basis.load, str(missing) + ".npz")
    raises(FileNotFoundError, "missing.toml", fastrod.Arm.load, str(missing) + ".toml")
    raises(FileNotFoundError, "missing.fastrod", fastrod.Reconstructor, missing.with_suffix(".fastrod"))
    raises(FileNotFoundError, "missing.npz", fastrod.Reconstructor(fastrod.Arm.preset("br2")).reconstruct_recording, missing.with_suffix(".npz"))
    raises(FileNotFoundError, "does not exist", fastrod.Model.load(MODEL).save, tmp_path / "no" / "such" / "dir" / "m.fastrod")


def test_corrupt_files(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip archive at all")
    raises(fastrod.FastrodError, "is not a readable .npz archive", fastrod.Recording.load, junk)
    raises(fastrod.FastrodError, "is not a usable fastrod model", fastrod.Model.load, junk)
    # a NumPy file that is not a recording names the missing array
    np.savez(tmp_path / "other.npz", something=np.zeros(3))
    raises(fastrod.FastrodError, "has no array `time`", fastrod.Recording.load, tmp_path / "other.npz")
    raises(fastrod.FastrodError, "not valid TOML", fastrod.Arm.from_toml, "length = [")
    raises(fastrod.FastrodError, "is neither a built-in arm", fastrod.Arm.preset, "octopuss")


def test_bad_settings(model):
    raises(fastrod.FastrodError, "refine_steps = -1 is out of range", fastrod.Reconstructor, model, refine_steps=-1)
    raises(fastrod.FastrodError, "eta", fastrod.Reconstructor, model, eta=-1.0)
    raises(fastrod.FastrodError, "fb", fastrod.Reconstructor, model, "fb", fb_step=-1.0)
    raises(fastrod.FastrodError, "chunk = -2 is out of range", fastrod.Reconstructor(model).reconstruct_recording, RECORDING, chunk=-2)
    raises(fastrod.FastrodError, "must be a Model, a Basis, an Arm", fastrod.Reconstructor, 42)
    raises(fastrod.FastrodError, "`kappa` has shape", fastrod.Arm.preset("br2").integrate, np.zeros((3, 5)))
    raises(fastrod.FastrodError, "NaN", fastrod.Arm.preset("br2").integrate, np.full((3, 99), np.nan))
    raises(fastrod.FastrodError, "arm description", fastrod.Arm.preset("br2").with_markers, [0.2, 0.1])


def test_out_of_another_reconstructor(model, recording, frame):
    x, d = frame
    lm_full = fastrod.Reconstructor(model.arm).reconstruct(x, d)
    raises(fastrod.FastrodError, "`out` is a FrameResult of another reconstructor", fastrod.Reconstructor(model).reconstruct, x, d, out=lm_full)


def test_recording_arrays_checked(model, recording):
    x, d = recording.marker_position, recording.marker_director
    raises(fastrod.FastrodError, r"`marker_director` has shape \(19, 3, 3, 3\) but must be \(20, 3, 3, 3\)", fastrod.Recording, x, d[:19], arm=model.arm)
    raises(fastrod.FastrodError, "needs its markers' arc lengths", fastrod.Recording, x, d)
    bad = x.copy()
    bad[5, 0, 0] = np.inf
    raises(fastrod.FastrodError, "frame 5: marker 0: `position` holds NaN or infinity", fastrod.Recording, bad, d, arm=model.arm)
    raises(fastrod.FastrodError, "frame 5", fastrod.Reconstructor(model).reconstruct_recording, bad, d)

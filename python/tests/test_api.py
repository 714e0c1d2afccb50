"""The API beyond the README: arms, strains → posture, J and its gradient, bases, models,
recordings, the per-frame call's input conversions, out= reuse, reset, covariance; and the
type stubs against the module."""

import ast
import pathlib
import pickle

import numpy as np
import pytest

import fastrod
from conftest import MODEL, RECORDING


@pytest.fixture(scope="module")
def br2():
    return fastrod.Arm.preset("br2")


def bent(arm, k1=0.0, k2=-3.0, k3=0.5):
    kappa, nu = arm.rest_strain()
    kappa[0], kappa[1], kappa[2] = k1, k2, k3
    return kappa, nu


def test_presets_and_descriptions(br2, tmp_path):
    assert fastrod.PRESETS == ["br2", "octopus"]
    assert br2.name == "br2" and br2.elements == 100 and br2.marker_count == 3
    assert br2.length == pytest.approx(0.288)
    np.testing.assert_allclose(br2.marker_arc_lengths, [0.096, 0.192, 0.288])
    assert br2.free_strains == ["kappa1", "kappa2", "kappa3"]
    assert br2.eta == 1e4
    assert br2.rest_lengths.shape == (100,) and br2.node_arc_lengths.shape == (101,)
    octopus = fastrod.Arm.preset("octopus")
    assert octopus.marker_count == 8 and len(octopus.free_strains) == 6
    # TOML and JSON round trips, files, pickling
    assert fastrod.Arm.from_toml(br2.to_toml()) == br2
    assert fastrod.Arm.from_json(br2.to_json()) == br2
    (tmp_path / "arm.toml").write_text(br2.to_toml())
    (tmp_path / "arm.json").write_text(br2.to_json())
    assert fastrod.Arm.load(tmp_path / "arm.toml") == br2
    assert fastrod.Arm.load(str(tmp_path / "arm.json")) == br2
    assert pickle.loads(pickle.dumps(br2)) == br2
    moved = br2.with_markers([0.1, 0.2, 0.288])
    assert moved != br2 and "marker arc lengths" in moved.difference(br2)
    assert br2.difference(br2) is None
    assert br2.with_eta(1e3).eta == 1e3


def test_integrate_a_constant_curvature_arc(br2):
    # a uniform bend about d2: the frames turn about d2 by κ·D0 per Voronoi point, the
    # tangent d3 of the last element by κ·(L − l0) from the first's, and the rod stays in
    # the plane normal to d2
    kappa, nu = bent(br2, 0.0, -3.0, 0.0)
    position, director = br2.integrate(kappa, nu)
    assert position.shape == (3, 101) and director.shape == (3, 3, 100)
    L, k, l0 = br2.length, 3.0, br2.rest_lengths[0]
    d3_first, d3_last = director[2, :, 0], director[2, :, -1]
    assert np.arccos(np.clip(d3_first @ d3_last, -1, 1)) == pytest.approx(k * (L - l0), rel=1e-9)
    d2 = director[1, :, 0]
    np.testing.assert_allclose((position - position[:, :1]).T @ d2, 0.0, atol=1e-14)
    # every element frame is a rotation (row form: rows d1, d2, d3)
    for q in np.moveaxis(director, 2, 0)[::17]:
        np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(q) == pytest.approx(1.0)
    # nu defaults to the rest strain
    p2, _ = br2.integrate(kappa)
    np.testing.assert_array_equal(p2, position)


def test_objective_and_its_gradient(br2):
    kappa, nu = bent(br2)
    x, d = br2.marker_poses(kappa, nu)
    assert x.shape == (3, 3) and d.shape == (3, 3, 3)
    exact = br2.objective(kappa, nu, x, d)
    assert exact.Phi == pytest.approx(0.0, abs=1e-24) and exact.J == pytest.approx(exact.U)
    assert exact.valid_markers == 3 and exact.gradient_kappa is None
    # away from the markers' strain, the gradient matches central differences
    k2 = kappa * 0.7
    t = br2.objective(k2, nu, x, d, gradient=True)
    assert t.J == pytest.approx(t.U + t.eta / 2 * t.Phi)
    assert t.error == pytest.approx(t.Phi / 3) and t.normalized_loss == pytest.approx(t.J / (t.eta * 3))
    g = t.gradient_kappa
    assert g.shape == (3, 99) and t.gradient_nu.shape == (3, 100)
    h = 1e-6
    for a, i in [(0, 3), (1, 50), (2, 98)]:
        kp, km = k2.copy(), k2.copy()
        kp[a, i] += h
        km[a, i] -= h
        fd = (br2.objective(kp, nu, x, d).J - br2.objective(km, nu, x, d).J) / (2 * h)
        assert g[a, i] == pytest.approx(fd, rel=1e-5, abs=1e-6)
    # an occluded marker drops out of Φ
    part = br2.objective(k2, nu, x, d, np.array([True, False, True]))
    assert part.valid_markers == 2 and part.Phi < t.Phi


def test_lm_full_recovers_exact_markers(br2):
    kappa, nu = bent(br2)
    x, d = br2.marker_poses(kappa, nu)
    r = fastrod.Reconstructor(br2)
    assert r.solver == "lm-full" and r.parameters == 0 and r.arm == br2
    res = r.reconstruct(x, d)
    assert res.status == "reconstructed" and not res.flagged and res.converged
    assert res.normalized_loss < 1e-3
    assert res.coefficients.shape == (0,)
    np.testing.assert_allclose(res.tip, res.position[:, -1])
    assert np.abs(res.tip - br2.integrate(kappa, nu)[0][:, -1]).max() < 2e-3


def test_inputs_are_converted_alike(model, recording):
    x, d, v = recording.marker_position[3], recording.marker_director[3], recording.valid[3]
    ref = fastrod.Reconstructor(model, "nn").reconstruct(x, d, v)
    variants = [
        (x.tolist(), d.tolist(), v.tolist()),  # nested lists
        (np.asfortranarray(x), np.asfortranarray(d), v),  # not C-contiguous
        (x[:, ::-1][:, ::-1], d.transpose(0, 2, 1).transpose(0, 2, 1), v),  # views
    ]
    for xv, dv, vv in variants:
        r = fastrod.Reconstructor(model, "nn").reconstruct(xv, dv, vv)
        np.testing.assert_array_equal(r.coefficients, ref.coefficients)
    # float32 is widened (then rounds differently: close, not equal)
    r32 = fastrod.Reconstructor(model, "nn").reconstruct(x.astype(np.float32), d.astype(np.float32), v)
    np.testing.assert_allclose(r32.coefficients, ref.coefficients, rtol=1e-3, atol=1e-3)
    ri = fastrod.Reconstructor(model, "nn").reconstruct(np.zeros((3, 3), dtype=np.int64), np.tile(np.eye(3, dtype=int), (3, 1, 1)))
    assert np.isfinite(ri.J)


def test_out_reuses_the_result(model, recording):
    r = fastrod.Reconstructor(model)
    first = r.reconstruct(recording.marker_position[0], recording.marker_director[0])
    held = first.position  # an array handed out before the reuse
    again = r.reconstruct(recording.marker_position[1], recording.marker_director[1], out=first)
    assert again is first
    fresh = fastrod.Reconstructor(model)
    fresh.reconstruct(recording.marker_position[0], recording.marker_director[0])
    ref = fresh.reconstruct(recording.marker_position[1], recording.marker_director[1])
    np.testing.assert_array_equal(held, ref.position)  # overwritten in place
    np.testing.assert_array_equal(again.coefficients, ref.coefficients)
    assert again.J == ref.J and again.iterations == ref.iterations
    # the library's last result
    np.testing.assert_array_equal(r.result().coefficients, ref.coefficients)


def test_warm_start_and_reset(model, recording):
    x, d, v = recording.marker_position, recording.marker_director, recording.valid
    r = fastrod.Reconstructor(model, "lm")
    assert r.sequential
    cold = r.reconstruct(x[5], d[5], v[5])
    r.reconstruct(x[6], d[6], v[6])
    warm = r.reconstruct(x[5], d[5], v[5])
    r.reset()
    again = r.reconstruct(x[5], d[5], v[5])
    np.testing.assert_array_equal(again.coefficients, cold.coefficients)
    assert warm.J == pytest.approx(cold.J, rel=1e-6)
    assert fastrod.Reconstructor(model, "nn").sequential is False


def test_flagged_frames(model, recording):
    r = fastrod.Reconstructor(model)
    none = r.reconstruct(recording.marker_position[9], recording.marker_director[9], recording.valid[9])
    assert none.flagged and none.status == "no_valid_markers" and np.isnan(none.J)
    assert not none.fitted.any() and np.isnan(none.coefficients).all()
    nn = fastrod.Reconstructor(model, "nn")
    occluded = nn.reconstruct(recording.marker_position[4], recording.marker_director[4], recording.valid[4])
    assert occluded.status == "occluded"
    served = r.reconstruct(recording.marker_position[4], recording.marker_director[4], recording.valid[4])
    assert not served.flagged and list(served.fitted) == [True, False, True]
    assert np.isnan(served.marker_misfit[1]) and np.isfinite(served.marker_misfit[[0, 2]]).all()


def test_covariance(model, recording):
    x, d = recording.marker_position[0], recording.marker_director[0]
    plain = fastrod.Reconstructor(model).reconstruct(x, d)
    assert plain.covariance is None and plain.information is None and plain.strain_variance is None
    res = fastrod.Reconstructor(model, covariance=True).reconstruct(x, d)
    c, h = res.covariance, res.information
    assert c.shape == (9, 9) and h.shape == (9, 9)
    np.testing.assert_allclose(c @ h, np.eye(9), atol=1e-6)
    full = fastrod.Reconstructor(model.arm, covariance=True).reconstruct(x, d)
    assert full.covariance is None and full.strain_variance.shape == (3 * 99,)
    batch = fastrod.Reconstructor(model, covariance=True).reconstruct_recording(recording)
    assert batch.covariance.shape == (20, 9, 9) and batch.strain_variance is None


def test_models_and_bases(model, recording, tmp_path):
    assert model.arm.name == "br2" and model.parameters == 9 and model.inputs == 27
    assert model.training["epochs"] == 20
    basis = model.basis
    assert basis.parameters == 9 and [c for c, _ in basis.explained_variance] == ["kappa1", "kappa2", "kappa3"]
    alpha = np.linspace(-1, 1, 9)
    kappa, nu = basis.strain(alpha)
    np.testing.assert_allclose(basis.project(kappa, nu), alpha, atol=1e-9)
    # the network alone, as a Reconstructor with nn gives (to the f32 network's round-off)
    a = model.coefficients(recording.marker_position[0], recording.marker_director[0])
    r = fastrod.Reconstructor(model, "nn").reconstruct(recording.marker_position[0], recording.marker_director[0])
    np.testing.assert_array_equal(a, r.coefficients)
    # files round trip; a basis and a path serve as sources
    basis.save(tmp_path / "basis.npz")
    b2 = fastrod.Basis.load(tmp_path / "basis.npz")
    assert fastrod.Reconstructor(b2).solver == "lm"
    model.save(tmp_path / "m.fastrod")
    assert fastrod.Reconstructor(str(tmp_path / "m.fastrod")).solver == "nn+lm"
    assert fastrod.Reconstructor(MODEL, "lm").parameters == 9


def test_recordings(model, recording, tmp_path):
    assert len(recording) == 20 and recording.marker_s.shape == (3,)
    assert recording.marker_position.shape == (20, 3, 3)
    assert recording.marker_director.shape == (20, 3, 3, 3)
    assert recording.valid.shape == (20, 3) and not recording.valid[9].any()
    assert recording.arm == model.arm and not recording.has_truth
    made = fastrod.Recording(recording.marker_position, recording.marker_director, recording.valid, time=recording.time, arm=model.arm)
    made.save(tmp_path / "r.npz")
    back = fastrod.Recording.load(tmp_path / "r.npz")
    for name in ("time", "marker_s", "marker_position", "marker_director", "valid"):
        np.testing.assert_array_equal(getattr(back, name), getattr(recording, name))
    # arrays, a path and a Recording give the same reconstruction
    r = fastrod.Reconstructor(model)
    a = r.reconstruct_recording(recording)
    b = r.reconstruct_recording(RECORDING)
    c = r.reconstruct_recording(recording.marker_position, recording.marker_director, recording.valid, time=recording.time)
    for other in (b, c):
        np.testing.assert_array_equal(a.coefficients, other.coefficients)
        np.testing.assert_array_equal(a.time, other.time)
    assert a.arm == model.arm and a.summary.startswith("nn+lm: 20 frames (") and "1 flagged" in a.summary
    chunked = r.reconstruct_recording(recording, chunk=5)
    assert chunked.flagged.sum() == 1


def test_stubs_name_what_the_module_has():
    stub = pathlib.Path(fastrod.__file__).with_name("_fastrod.pyi")
    tree = ast.parse(stub.read_text())
    assert (pathlib.Path(fastrod.__file__).with_name("py.typed")).exists()
    names = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    public = {n for n in fastrod.__all__ if not n.isupper() and not n.startswith("__")}
    assert public <= names, f"missing from the stubs: {public - names}"
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        real = getattr(fastrod, cls.name)
        for item in cls.body:
            member = getattr(item, "name", None) or getattr(getattr(item, "target", None), "id", None)
            if member and not member.startswith("__"):
                assert hasattr(real, member), f"{cls.name}.{member} is in the stubs but not in the module"
    for obj in (fastrod.Reconstructor, fastrod.Reconstructor.reconstruct, fastrod.Arm.integrate, fastrod.simulate):
        assert obj.__doc__ and len(obj.__doc__) > 40


def test_the_package_docstring_example_runs():
    import doctest

    failures, tried = doctest.testmod(fastrod, verbose=False)
    assert tried >= 4 and failures == 0

"""docs/python.md's examples (its ```python blocks, in order, in one namespace) run as
written from a folder holding the repository's tests/data, and their results hold: the
loop with `out=` ends where the batch call does, and a constant bend integrates to the discrete arc."""

import math
import re

import numpy as np

from conftest import DATA, REPO


def test_the_python_guide_runs_as_written(tmp_path, monkeypatch, capsys):
    text = (REPO / "docs" / "python.md").read_text(encoding="utf-8")
    # ```python blocks only: ```python no-run ones are left out
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) >= 3, "docs/python.md should have its examples as ```python blocks"
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "data").symlink_to(DATA)
    monkeypatch.chdir(tmp_path)
    ns = {"__name__": "__main__"}
    for i, code in enumerate(blocks):
        exec(compile(code, f"docs/python.md block {i + 1}", "exec"), ns)
    printed = capsys.readouterr().out

    # §2 and §3: the warm-started loop (reusing its result) ends where the batch call does
    result, reconstruction = ns["result"], ns["reconstruction"]
    assert len(reconstruction) == 20 and not result.flagged
    assert abs(result.J - reconstruction.J[-1]) <= 1e-12 * max(1.0, abs(result.J))
    np.testing.assert_allclose(result.position, reconstruction.position[-1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ns["tip"], result.position[:, -1])
    assert "J" in printed  # the summary was printed
    assert (tmp_path / "reconstruction.npz").exists()

    # §5: κ1 = 2 /m on the unstretched uniform grid: n elements of length l, each turned by
    # θ = κ1·l from the one before (docs/conventions.md §2), so the chord base → tip is
    # l·sin(nθ/2)/sin(θ/2) (→ 2R·sin(L/2R) of the arc of radius R = 1/2 as n grows)
    arm, position = ns["arm"], ns["position"]
    l, n = arm.rest_lengths, arm.elements
    assert np.ptp(l) < 1e-15
    theta = 2.0 * l[0]
    chord = l[0] * math.sin(n * theta / 2) / math.sin(theta / 2)
    assert abs(np.linalg.norm(position[:, -1] - position[:, 0]) - chord) < 1e-12
    assert abs(chord - math.sin(arm.length)) < 1e-5
    terms = ns["terms"]
    assert terms.Phi < 1e-20  # exact marker poses: no mismatch
    assert terms.gradient_kappa.shape == ns["kappa"].shape

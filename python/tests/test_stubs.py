"""The type stubs against the compiled module (mypy's stubtest: every name, signature and
class of fastrod._fastrod), and the README's and docs/python.md's examples type-checked
with `mypy --strict` through them. Needs mypy: skipped with a message without it, a failure
when FASTROD_REQUIRE_MYPY is set (as .ci/run does). Each takes 10–20 s (mypy reads NumPy's
stubs from a cold cache)."""

import os
import re
import subprocess
import sys

import pytest

from conftest import REPO


def mypy_or_skip():
    try:
        import mypy  # noqa: F401
    except ImportError:
        if os.environ.get("FASTROD_REQUIRE_MYPY"):
            pytest.fail("mypy is not installed, and FASTROD_REQUIRE_MYPY asks for the stub checks")
        pytest.skip("mypy is not installed (pip install mypy): the type stubs are not checked")


def run(args, cwd):
    p = subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def test_the_stubs_match_the_compiled_module(tmp_path):
    mypy_or_skip()
    # PEP 800's @disjoint_base is left out: it needs typing_extensions ≥ 4.15 of users
    code, out = run(
        ["mypy.stubtest", "--ignore-disjoint-bases", "--mypy-config-file", os.devnull, "fastrod._fastrod"],
        cwd=tmp_path,
    )
    assert code == 0, out


def test_the_examples_type_check_strictly(tmp_path):
    mypy_or_skip()
    blocks = []
    for doc in ("README.md", "docs/python.md"):
        text = (REPO / doc).read_text(encoding="utf-8")
        found = re.findall(r"^```python(?: no-run)?\n(.*?)^```", text, flags=re.S | re.M)
        assert found, f"{doc} has no ```python example"
        blocks += [(doc, i, b) for i, b in enumerate(found)]
    files = []
    for doc, i, code in blocks:
        f = tmp_path / f"{doc.replace('/', '_').replace('.', '_')}_{i}.py"
        # docs/python.md's blocks run in one namespace: each sees the names of those before
        if doc == "docs/python.md":
            code = "".join(b for d, j, b in blocks if d == doc and j < i) + code
        f.write_text("import fastrod\n" + code, encoding="utf-8")
        files.append(f.name)
    code, out = run(["mypy", "--strict", "--no-incremental", *files], cwd=tmp_path)
    assert code == 0, out

"""Shared fixtures: the repository's test data and the `fastrod` command line."""

import os
import pathlib
import shutil
import subprocess

import pytest

try:
    import fastrod
except ModuleNotFoundError as e:  # the source folder python/fastrod, not the installed package
    raise ImportError(
        f"{e}: `import fastrod` found the source folder, which has no compiled module. "
        "Install the package (pip install ./python) and run pytest from outside python/, "
        "e.g. `python -m pytest python/tests` from the repository's root"
    ) from e

REPO = pathlib.Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
MODEL = DATA / "br2_small.fastrod"
RECORDING = DATA / "br2_small_recording.npz"


def pytest_report_header(config):
    return f"fastrod {fastrod.__version__} from {pathlib.Path(fastrod.__file__).parent}"


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def model():
    return fastrod.Model.load(MODEL)


@pytest.fixture(scope="session")
def recording():
    return fastrod.Recording.load(RECORDING)


@pytest.fixture(scope="session")
def cli():
    """The `fastrod` binary: $FASTROD_BIN, the workspace's release build, or built now."""
    given = os.environ.get("FASTROD_BIN")
    if given:
        return pathlib.Path(given)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    binary = target / "release" / "fastrod"
    if not binary.exists():
        cargo = shutil.which("cargo")
        assert cargo, "the tests compare with the `fastrod` command line: install Rust (cargo) or set FASTROD_BIN"
        subprocess.run(
            [cargo, "build", "--release", "--bin", "fastrod"], cwd=REPO, check=True
        )
    assert binary.exists(), f"no fastrod binary at {binary}"
    return binary


def run_cli(cli, *args, cwd=None):
    """Runs the command line; returns its completed process (asserting success)."""
    p = subprocess.run(
        [str(cli), *map(str, args)], cwd=cwd, capture_output=True, text=True
    )
    assert p.returncode == 0, f"fastrod {' '.join(map(str, args))} failed:\n{p.stderr}"
    return p

"""Shared test setup. Typer/rich must not colour captured output (LIBRARY_NOTES.md)."""

import os
from pathlib import Path

os.environ["_TYPER_FORCE_DISABLE_TERMINAL"] = "1"
os.environ.setdefault("NO_COLOR", "1")
os.environ.pop("FORCE_COLOR", None)

import data_paths  # noqa: E402
import pytest  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SAMPLE_TRIALS = REPO / "sample_trials"


def _need_marin() -> None:
    """Skip (or, with SEATRIAL_REQUIRE_DATA=1, fail) when the MARIN data is absent."""
    reason = data_paths.marin_missing()
    if reason:
        if data_paths.data_required():
            pytest.fail(f"{reason}; {data_paths.REQUIRE_ENV} is set", pytrace=False)
        pytest.skip(reason)


def _need_shared(name: str) -> None:
    """Skip (or, with SEATRIAL_REQUIRE_DATA=1, fail) when the real data set ``name`` is absent."""
    reason = data_paths.shared_missing(name)
    if reason:
        if data_paths.data_required():
            pytest.fail(f"{reason}; {data_paths.REQUIRE_ENV} is set", pytrace=False)
        pytest.skip(reason)


E2E_DIR = REPO / "tests" / "e2e"


#: the tests of tests/slow_tests.txt (path::function), marked ``slow`` below
SLOW_LIST = Path(__file__).parent / "slow_tests.txt"


def slow_tests() -> set[str]:
    """The ``path::function`` lines of tests/slow_tests.txt (comments and blanks aside)."""
    lines = SLOW_LIST.read_text(encoding="utf-8").splitlines()
    return {ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")}


def pytest_collection_modifyitems(config, items):
    """Every test under tests/e2e/ (whole runs as a user or an operator meets them) is marked
    ``e2e``, and every test listed in tests/slow_tests.txt ``slow``: ``make test-fast`` leaves
    both out."""
    slow = slow_tests()
    root = Path(__file__).parent.parent
    for item in items:
        path = Path(str(item.fspath)).resolve()
        if E2E_DIR in path.parents:
            item.add_marker(pytest.mark.e2e)
        name = getattr(item, "originalname", None) or item.name.split("[")[0]
        rel = path.relative_to(root).as_posix()
        if rel in slow or f"{rel}::{name}" in slow:
            item.add_marker(pytest.mark.slow)


def pytest_runtest_setup(item):
    if item.get_closest_marker("marin") is not None:
        _need_marin()
    for mark in item.iter_markers("shared_data"):
        for name in mark.args:
            _need_shared(name)


@pytest.fixture(scope="session")
def shared_data():
    """``shared_data(name)`` -> the folder of a real data set of ../shared/data (tests/data_paths.py);
    skips (fails under SEATRIAL_REQUIRE_DATA=1) when it is absent."""
    def get(name: str) -> Path:
        _need_shared(name)
        return data_paths.shared_dir(name)
    return get


@pytest.fixture(scope="session")
def marin_dir() -> Path:
    """The folder of the MARIN KVLCC2 files (tests/data_paths.py); skips when absent."""
    _need_marin()
    return data_paths.marin_dir()


@pytest.fixture(scope="session")
def sample_run(tmp_path_factory):
    """The whole pipeline run once on the committed sample_trials/ (real DuckDB file,
    real traces). Returns (out_dir, RunSummary). Tests must not modify it: copy first."""
    from seatrial.run import driver
    from seatrial.run.jobs import RunOptions

    out = tmp_path_factory.mktemp("sample_out")
    summary = driver.run(RunOptions(archive=SAMPLE_TRIALS, out=out, executor="local",
                                           workers=2, traces="flagged"))
    return out, summary

"""Shared fixtures: the repository's data files and the `thaus` CLI to compare with."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "data" / "scenarios"


def thaus_bin():
    """The CLI: $THAUS_BIN (set by `cargo xtask test`), else a built one in target/."""
    env = os.environ.get("THAUS_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "thaus"
        if p.exists():
            return str(p)
    found = shutil.which("thaus")
    if found:
        return found
    pytest.skip("no thaus CLI built (set THAUS_BIN or run `cargo build -p thaus-cli`)")


@pytest.fixture(scope="session")
def cli():
    exe = thaus_bin()

    def run(*args, **kw):
        out = subprocess.run(
            [exe, *map(str, args)], capture_output=True, text=True, check=False, **kw
        )
        assert out.returncode == 0, out.stderr
        return out.stdout

    return run


@pytest.fixture(scope="session")
def scenarios():
    return SCENARIOS


@pytest.fixture(scope="session")
def root():
    return ROOT

"""thaus.run gives the CSV files of `thaus run` for the same seed."""

import csv

import numpy as np
import pytest

import thaus

# solve_time_us is a wall time: the one column that differs between two runs.
MACHINE_DEPENDENT = {"solve_time_us"}


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def as_float(cell):
    return float(cell) if cell != "" else np.nan


def check_table(got, path):
    header, rows = read_csv(path)
    assert list(got.keys()) == header, (path.name, list(got.keys()), header)
    for j, col in enumerate(header):
        if col in MACHINE_DEPENDENT:
            continue
        cells = [r[j] for r in rows]
        values = got[col]
        assert len(values) == len(cells), (path.name, col)
        if values.dtype.kind in "US":
            assert list(values) == cells, (path.name, col)
        else:
            want = np.array([as_float(c) for c in cells])
            np.testing.assert_array_equal(values.astype(float), want, err_msg=f"{path.name} {col}")


@pytest.mark.parametrize(
    "file,controller",
    [("s3_static_diver.toml", None), ("s5_closed_loop.toml", "pclrhc")],
)
def test_run_equals_the_cli(cli, scenarios, tmp_path, file, controller):
    path = scenarios / file
    args = ["run", path, "--out", tmp_path / "out"]
    if controller:
        args += ["--controller", controller]
    cli(*args)
    s = thaus.Scenario.load(path)
    logs = thaus.run(s, controller=controller, seed=None)
    out = tmp_path / "out"
    for table in ["truth", "divers", "measurements", "controls", "beliefs", "planner"]:
        if (out / f"{table}.csv").exists():
            assert table in logs, table
            check_table(logs[table], out / f"{table}.csv")
        else:
            assert table not in logs, table
    assert logs["summary"]["steps"] + 1 == len(logs["truth"]["t"])


def test_seed_changes_the_run_and_is_reproducible(scenarios):
    s = thaus.Scenario.load(scenarios / "s3_static_diver.toml")
    a = thaus.run(s, seed=5)["truth"]
    b = thaus.run(s, seed=5)["truth"]
    c = thaus.run(s, seed=6)["truth"]
    np.testing.assert_array_equal(a["x"], b["x"])
    assert not np.array_equal(a["x"], c["x"])


def test_run_arguments(scenarios):
    with pytest.raises(ValueError, match="controller"):
        thaus.run(scenarios / "s3_static_diver.toml", controller="nobody")
    with pytest.raises(ValueError, match="no \\[world\\]"):
        thaus.run(scenarios / "s5_rendezvous.toml")
    with pytest.raises(ValueError, match="vehicle"):
        thaus.run(scenarios / "s3_static_diver.toml", vehicle="submarine")

"""Bad arguments raise typed exceptions naming themselves, and never crash the interpreter."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import thaus
from thaus import _thaus, chance

TYPED = (TypeError, ValueError, OSError)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
junk = st.one_of(
    st.none(),
    st.text(max_size=5),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    floats,
    st.lists(st.one_of(floats, st.text(max_size=2)), max_size=7),
    hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=7), elements=floats),
    st.dictionaries(st.text(max_size=2), floats, max_size=2),
)

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)


@pytest.fixture(scope="module")
def planner():
    return thaus.Planner(thaus.Problem(horizon=5))


def call(f, *args, **kw):
    """f's result, or None when it raised one of the typed exceptions."""
    try:
        return f(*args, **kw)
    except TYPED as e:
        assert str(e), "an exception without a message"
        return None


@SETTINGS
@given(mean=junk, cov=junk, divers=junk)
def test_planner_arguments(planner, mean, cov, divers):
    call(planner.plan, mean, cov, divers)


@SETTINGS
@given(mean=hnp.arrays(np.float64, 6, elements=floats), cov=hnp.arrays(np.float64, (6, 6), elements=floats),
       dmean=hnp.arrays(np.float64, 4, elements=floats), dcov=hnp.arrays(np.float64, (4, 4), elements=floats))
def test_planner_numbers(planner, mean, cov, dmean, dcov):
    plan = call(planner.step, mean, cov, [(dmean, dcov)])
    if plan is not None:
        assert plan.controls.shape == (5, 3)


@SETTINGS
@given(delta=junk, radius=junk, cov=junk, source=st.sampled_from(["table", "small-object", "exact", "x"]))
def test_kappa_arguments(delta, radius, cov, source):
    call(chance.kappa, delta, radius, cov, source if source != "exact" else "small-object")


@SETTINGS
@given(offset=junk, radius=junk, cov=junk)
def test_collision_probability_arguments(offset, radius, cov):
    call(chance.collision_probability, offset, radius, cov)


@SETTINGS
@given(alpha=junk, chi=junk, cov=junk, beta=junk)
def test_tighten_arguments(alpha, chi, cov, beta):
    call(chance.tighten, alpha, chi, cov, beta)


@SETTINGS
@given(mean=junk, cov=junk, dt=floats, y=junk)
def test_filter_arguments(mean, cov, dt, y):
    kf = call(thaus.DiverKf, mean, cov, dt=dt)
    if kf is not None:
        call(kf.predict)
        call(kf.update, y)
    ekf = call(thaus.RobotEkf, mean, cov)
    if ekf is not None:
        call(ekf.predict, y)
        call(ekf.update, y)


@SETTINGS
@given(runs=st.integers(min_value=-5, max_value=2**64 + 5), seed=st.integers(min_value=-1, max_value=2**64),
       threads=st.one_of(st.none(), st.integers(min_value=-1, max_value=5000)),
       shard=st.one_of(st.none(), st.text(max_size=6), st.tuples(st.integers(-2, 5), st.integers(-2, 5)), floats))
def test_campaign_arguments(scenarios, runs, seed, threads, shard):
    # Only argument checking: a valid call would run, so runs stays 0 or is refused.
    if isinstance(runs, int) and 0 < runs <= 2**64 - 1 and (shard is None or isinstance(shard, (str, tuple))):
        runs = 0
    call(thaus.campaign, scenarios / "s3_static_diver.toml", runs, seed, threads=threads, shard=shard)


@SETTINGS
@given(text=st.text(max_size=200))
def test_scenario_text(text):
    call(thaus.Scenario.parse, text)


def test_scenario_errors_name_the_file_key_and_value(tmp_path, scenarios):
    bad = tmp_path / "bad.toml"
    text = (scenarios / "s5_rendezvous.toml").read_text().replace("delta = 0.01", "delta = 0.75", 1)
    bad.write_text(text)
    with pytest.raises(ValueError) as e:
        thaus.Scenario.load(bad)
    msg = str(e.value)
    assert "bad.toml" in msg and "planning.delta" in msg and "0.75" in msg, msg
    with pytest.raises(FileNotFoundError, match="nowhere.toml"):
        thaus.Scenario.load(tmp_path / "nowhere.toml")
    with pytest.raises(TypeError):
        thaus.Scenario.load(42)


def test_a_rust_panic_is_a_runtime_error():
    with pytest.raises(RuntimeError, match="panic"):
        _thaus._panic_for_test()
    # The interpreter and the module are still fine afterwards.
    assert chance.kappa(0.01, 1.0, np.eye(2) * 0.1) > 0

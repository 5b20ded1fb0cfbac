"""Planner.plan equals `thaus plan`'s JSON, in every mode and kappa combination."""

import itertools
import json

import numpy as np
import pytest

import thaus

TOL = 1e-12


def close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (what, a.shape, b.shape)
    err = np.abs(a - b) / np.maximum(1.0, np.abs(b))
    assert np.all(err <= TOL), (what, float(err.max()))


@pytest.mark.parametrize("mode,kappa", list(itertools.product(["ol", "pcl"], ["table", "small-object"])))
def test_plan_equals_the_cli(cli, scenarios, mode, kappa):
    path = scenarios / "s5_rendezvous.toml"
    want = json.loads(cli("plan", path, "--mode", mode, "--kappa", kappa))
    s = thaus.Scenario.load(path)
    planner = thaus.Planner(s, mode=mode, kappa=kappa)
    plan = planner.plan(*s.planning_beliefs())
    got = plan.to_dict()
    for k in ["mode", "kappa", "horizon", "status", "stop_reason", "fallback", "initial_guess", "iterations", "qp_iterations"]:
        assert got[k] == want[k], k
    for k in ["dt", "kkt_residual", "nlp_kkt", "penalty", "cost", "max_violation"]:
        close(got[k], want[k], k)
    for k, v in want["nlp_kkt_parts"].items():
        if v is None:
            assert got["nlp_kkt_parts"][k] is None, k
        else:
            close(got["nlp_kkt_parts"][k], v, k)
    m = want["horizon"]
    assert plan.controls.shape == (m, 3)
    assert plan.means.shape == (m + 1, 6)
    assert plan.covariances.shape == (m + 1, 6, 6)
    close(plan.controls, want["controls"], "controls")
    close(plan.means, want["means"], "means")
    close(plan.covariances.reshape(m + 1, 36), want["covariances"], "covariances")
    close(plan.diver_means, want["diver_means"], "diver_means")
    close(plan.goals, want["goals"], "goals")
    close(plan.kappa_values, want["kappa_values"], "kappa_values")
    close(plan.collision_probability, want["collision_probability"], "collision_probability")


def test_step_is_warm_started_and_plan_is_not(scenarios):
    s = thaus.Scenario.load(scenarios / "s5_rendezvous.toml")
    beliefs = s.planning_beliefs()
    planner = thaus.Planner(s)
    cold = planner.plan(*beliefs)
    first = planner.step(*beliefs)
    np.testing.assert_array_equal(first.controls, cold.controls)
    second = planner.step(*beliefs)
    assert second.feasible
    # plan() never touches the warm start, and stays the cold solve.
    np.testing.assert_array_equal(planner.plan(*beliefs).controls, cold.controls)
    planner.reset()
    np.testing.assert_array_equal(planner.step(*beliefs).controls, cold.controls)


def test_problem_from_keywords():
    problem = thaus.Problem(mode="ol", horizon=10, walls=(-2.0, 8.0, -4.0, 4.0))
    assert (problem.mode, problem.horizon, problem.divers) == ("ol", 10, 1)
    planner = thaus.Planner(problem)
    robot_cov = np.diag([0.1, 0.1, 0.05, 0.05, 0.05, 0.01]) ** 2
    diver = (np.array([2.0, -1.5, 0.25, 0.0]), np.diag([0.1, 0.1, 0.05, 0.05]) ** 2, 0.0)
    plan = planner.step(np.zeros(6), robot_cov, [diver])
    assert plan.feasible and plan.status in ("converged", "budget_exceeded")
    assert plan.controls.shape == (10, 3) and plan.covariances.shape == (11, 6, 6)
    assert plan.kappa_values.shape == (1, 10)
    assert np.all(plan.collision_probability <= 0.01 * (1 + 1e-9))


def test_bad_problem_arguments_name_themselves():
    with pytest.raises(ValueError, match="mode"):
        thaus.Problem(mode="closed")
    with pytest.raises(ValueError, match="horizon = 0"):
        thaus.Problem(horizon=0)
    with pytest.raises(ValueError, match="delta"):
        thaus.Problem(delta=0.7)
    with pytest.raises(TypeError):
        thaus.Planner(42)
    planner = thaus.Planner(thaus.Problem(horizon=5))
    with pytest.raises(ValueError, match="robot_cov"):
        planner.plan(np.zeros(6), np.eye(5), [])
    with pytest.raises(ValueError, match="divers"):
        planner.plan(np.zeros(6), np.eye(6) * 0.01, [])
    with pytest.raises(ValueError, match=r"robot\.mean\[2\]"):
        planner.plan([0, 0, np.nan, 0, 0, 0], np.eye(6) * 0.01, [(np.zeros(4), np.eye(4) * 0.01)])

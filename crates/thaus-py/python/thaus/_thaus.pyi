"""Type stubs of the native module ``thaus._thaus`` (crates/thaus-py/src/)."""

from __future__ import annotations

import os
from typing import Any, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Float64Array = npt.NDArray[np.float64]
PathLike = Union[str, "os.PathLike[str]"]
DiverBeliefArg = Union[Tuple[ArrayLike, ArrayLike], Tuple[ArrayLike, ArrayLike, float]]
Mode = Literal["ol", "pcl"]
KappaName = Literal["table", "small-object"]

class Scenario:
    """A validated scenario file (``thaus scenario check``'s validation and messages)."""

    @staticmethod
    def load(path: PathLike) -> Scenario:
        """Loads and validates a file: FileNotFoundError/OSError when unreadable,
        ValueError naming the file, key and value when invalid."""
    @staticmethod
    def parse(text: str, path: PathLike = "<string>") -> Scenario:
        """Parses and validates scenario text (``path`` for messages only)."""
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def text(self) -> str: ...
    @property
    def sha256(self) -> str:
        """SHA-256 of the file's bytes, lower-case hex."""
    @property
    def has_planning(self) -> bool: ...
    @property
    def has_world(self) -> bool: ...
    @property
    def controllers(self) -> list[str]:
        """The ``[[controllers]]`` names in file order."""
    def planning_beliefs(
        self,
    ) -> Tuple[Float64Array, Float64Array, list[Tuple[Float64Array, Float64Array, float]]]:
        """``(robot_mean (6,), robot_cov (6, 6), [(mean (4,), cov (4, 4), heading), ...])``
        of ``[planning]``: the beliefs ``thaus plan`` solves from."""

class Problem:
    """A receding-horizon planning problem (defaults: S5)."""

    def __init__(
        self,
        *,
        divers: int = 1,
        mode: Mode = "pcl",
        horizon: int = 20,
        kappa: KappaName = "table",
        walls: Optional[Tuple[float, float, float, float]] = None,
        delta: float = 0.01,
        robot_radius: float = 0.5,
        diver_radius: float = 0.5,
        goal_diver: int = 0,
        goal_right: float = 2.0,
        goal_ahead: float = 0.0,
        beta: float = 0.99,
        dt: float = 0.25,
        max_iterations: Optional[int] = None,
    ) -> None: ...
    @staticmethod
    def from_scenario(scenario: Union[Scenario, PathLike]) -> Problem:
        """The file's ``[planning]`` problem and solver settings."""
    @property
    def mode(self) -> Mode: ...
    @property
    def kappa(self) -> KappaName: ...
    @property
    def horizon(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def divers(self) -> int: ...
    @property
    def combined_radius(self) -> float: ...

class Plan:
    """A planning step's result; arrays in stage order."""

    @property
    def status(self) -> Literal["converged", "budget_exceeded", "infeasible"]: ...
    @property
    def feasible(self) -> bool: ...
    @property
    def stop_reason(
        self,
    ) -> Optional[Literal["iteration_budget", "time_budget", "stalled", "not_stationary"]]: ...
    @property
    def initial_guess(
        self,
    ) -> Literal["zero", "warm", "given", "goal_seeking", "stop_and_keep_clear"]: ...
    @property
    def fallback(self) -> Optional[Literal["previous_tail", "stop_and_keep_clear", "last_iterate"]]: ...
    @property
    def mode(self) -> Mode: ...
    @property
    def kappa(self) -> KappaName: ...
    @property
    def dt(self) -> float: ...
    @property
    def horizon(self) -> int: ...
    @property
    def iterations(self) -> int: ...
    @property
    def qp_iterations(self) -> int: ...
    @property
    def solve_time_us(self) -> float: ...
    @property
    def kkt_residual(self) -> float: ...
    @property
    def nlp_kkt(self) -> float:
        """The first-order certificate of the planning problem (docs/optimality.md)."""
        ...
    @property
    def nlp_kkt_parts(self) -> dict[str, float | int | None]:
        """stationarity, feasibility, complementarity, violation_stationarity, active, binding."""
        ...
    @property
    def penalty(self) -> float: ...
    @property
    def cost(self) -> float: ...
    @property
    def max_violation(self) -> float: ...
    @property
    def controls(self) -> Float64Array:
        """(m, 3): [X, Y, N] of stages 0..m-1."""
    @property
    def means(self) -> Float64Array:
        """(m+1, 6): [x, y, psi, u, v, r]."""
    @property
    def covariances(self) -> Float64Array:
        """(m+1, 6, 6)."""
    @property
    def diver_means(self) -> Float64Array:
        """(D, m+1, 4): [x, y, vx, vy]."""
    @property
    def diver_covariances(self) -> Float64Array:
        """(D, m+1, 4, 4)."""
    @property
    def goals(self) -> Float64Array:
        """(m+1, 2)."""
    @property
    def kappa_values(self) -> Float64Array:
        """(D, m): stages 1..m."""
    @property
    def collision_probability(self) -> Float64Array:
        """(D, m): exact P(collision) at the planned beliefs, stages 1..m."""
    def to_dict(self) -> dict[str, Any]:
        """Every field under the keys of ``thaus plan``'s JSON."""
    def predicted_start(
        self, headings: Optional[Sequence[float]] = None
    ) -> Tuple[Float64Array, Float64Array, list[Tuple[Float64Array, Float64Array, float]]]:
        """The stage-1 beliefs: the arguments of the next receding-horizon step."""

class Planner:
    """OLRHC / PCLRHC receding-horizon planner."""

    def __init__(
        self,
        problem: Union[Scenario, PathLike, Problem],
        *,
        mode: Optional[Mode] = None,
        kappa: Optional[KappaName] = None,
        horizon: Optional[int] = None,
    ) -> None: ...
    def plan(
        self,
        robot_mean: ArrayLike,
        robot_cov: ArrayLike,
        divers: Optional[Sequence[DiverBeliefArg]] = None,
    ) -> Plan:
        """One cold solve, as ``thaus plan``; the warm start is left alone."""
    def step(
        self,
        robot_mean: ArrayLike,
        robot_cov: ArrayLike,
        divers: Optional[Sequence[DiverBeliefArg]] = None,
    ) -> Plan:
        """One receding-horizon step, warm-started from the previous one."""
    def reset(self) -> None:
        """The next step starts cold."""
    @property
    def problem(self) -> Problem: ...

UpdateResult = Literal["accepted", "gated", "non_finite", "singular"]

class RobotEkf:
    """The robot EKF on the coupled model, holding its belief over [x, y, psi, u, v, r]."""

    def __init__(
        self,
        mean: ArrayLike,
        cov: ArrayLike,
        *,
        dt: float = 0.25,
        measurement_cov: Optional[ArrayLike] = None,
        gate_probability: Optional[float] = 0.9999,
    ) -> None: ...
    def predict(self, u: ArrayLike) -> None:
        """Prediction with the body command [X, Y, N]."""
    def update(self, y: ArrayLike) -> UpdateResult:
        """Update with a pose [x, y, psi]; a refused one leaves the belief unchanged."""
    @property
    def mean(self) -> Float64Array: ...
    @property
    def cov(self) -> Float64Array: ...
    @property
    def nis(self) -> Optional[float]: ...
    @property
    def gate_threshold(self) -> float: ...

class DiverKf:
    """The constant-velocity diver Kalman filter, holding its belief over [x, y, vx, vy]."""

    def __init__(
        self,
        mean: ArrayLike,
        cov: ArrayLike,
        *,
        dt: float = 0.25,
        w_d: Optional[ArrayLike] = None,
        v_d: Optional[ArrayLike] = None,
        gate_probability: Optional[float] = None,
    ) -> None: ...
    def predict(self) -> None: ...
    def update(self, y: ArrayLike) -> UpdateResult: ...
    @property
    def mean(self) -> Float64Array: ...
    @property
    def cov(self) -> Float64Array: ...
    @property
    def nis(self) -> Optional[float]: ...
    @property
    def F(self) -> Float64Array: ...
    @property
    def Q(self) -> Float64Array: ...
    @property
    def H(self) -> Float64Array: ...
    @property
    def R(self) -> Float64Array: ...

class CampaignResult:
    """A campaign's (or a shard's) jobs; picklable."""

    @property
    def episodes(self) -> dict[str, Any]:
        """The columns of ``episodes.csv`` as arrays (controller, error: lists of str)."""
    def episodes_csv(self) -> bytes: ...
    def timing_csv(self) -> bytes: ...
    def summary(self) -> dict[str, dict[str, Any]]:
        """Per controller: the statistics of ``summary.json``'s ``controllers``."""
    @property
    def runs(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def shard(self) -> str: ...
    @property
    def controllers(self) -> list[str]: ...
    @property
    def scenario(self) -> str: ...
    @property
    def scenario_sha256(self) -> str: ...
    @property
    def wall_time_s(self) -> float: ...
    def __len__(self) -> int: ...

def campaign(
    scenario: Union[Scenario, PathLike],
    runs: int,
    seed: int,
    threads: Optional[int] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    controllers: Optional[Sequence[str]] = None,
) -> CampaignResult:
    """Runs the campaign (GIL released); ``shard`` "I/K" or (I, K)."""

def campaign_merge(results: Sequence[CampaignResult]) -> CampaignResult:
    """Pools shards exactly, as ``thaus campaign merge``."""

def _run(
    scenario: Union[Scenario, PathLike],
    controller: Optional[str] = None,
    seed: Optional[int] = None,
    vehicle: Optional[Literal["coupled", "decoupled"]] = None,
) -> dict[str, Any]: ...
def _kappa(delta: ArrayLike, radius: ArrayLike, cov: ArrayLike, source: str) -> Float64Array: ...
def _collision_probability(offset: ArrayLike, radius: ArrayLike, cov: ArrayLike) -> Float64Array: ...
def _tighten(alpha: ArrayLike, chi: ArrayLike, cov: ArrayLike, beta: float, dim: int) -> Float64Array: ...
def _campaign_from_state(state: tuple) -> CampaignResult: ...
def _panic_for_test() -> None: ...

"""THAUS from Python: diver-relative AUV navigation with NumPy arrays in and out.

The package wraps the Rust library (the crates of the THAUS workspace) through the native
module ``thaus._thaus``; every number is the library's, as the ``thaus`` CLI prints it.

* :class:`Scenario` -- scenario files (``Scenario.load(path)``);
* :class:`Problem`, :class:`Planner`, :class:`Plan` -- OLRHC / PCLRHC planning;
* :mod:`thaus.chance` -- kappa, the exact collision probability, linear tightening;
* :class:`RobotEkf`, :class:`DiverKf` -- the filters;
* :func:`run` -- one closed-loop run, its logs as dicts of arrays;
* :func:`campaign`, :func:`campaign_merge` -- seeded campaigns, sharded and pooled.

Bad arguments raise ``TypeError`` or ``ValueError`` naming the argument (or the file key)
and the value; a Rust panic arrives as ``RuntimeError``.
"""

from __future__ import annotations

import numpy as _np

from . import _thaus
from . import chance
from ._thaus import (
    CampaignResult,
    DiverKf,
    Plan,
    Planner,
    Problem,
    RobotEkf,
    Scenario,
    campaign,
    campaign_merge,
)

__version__ = _thaus.__version__

__all__ = [
    "CampaignResult",
    "DiverKf",
    "Plan",
    "Planner",
    "Problem",
    "RobotEkf",
    "Scenario",
    "campaign",
    "campaign_merge",
    "chance",
    "run",
]


def run(scenario, controller=None, seed=None, vehicle=None):
    """Runs a closed-loop scenario once and returns its logs.

    ``scenario`` is a :class:`Scenario` or a path; ``controller`` a ``[[controllers]]``
    name (default: the first); ``seed`` replaces the file's world seed; ``vehicle``
    (``"coupled"`` or ``"decoupled"``) its plant.

    Returns a dict of tables ``truth``, ``divers``, ``measurements``, ``controls`` and,
    where the controller keeps them, ``beliefs`` and ``planner`` -- each a dict of NumPy
    arrays named as the columns of ``thaus run``'s CSV files (NaN for an empty cell), so
    ``pandas.DataFrame(logs["truth"])`` is ``truth.csv`` -- and ``summary``, a dict of
    numbers.
    """
    logs = _thaus._run(scenario, controller=controller, seed=seed, vehicle=vehicle)
    for name, table in logs.items():
        if name == "summary":
            continue
        for col, values in table.items():
            if isinstance(values, list):
                table[col] = _np.asarray(values, dtype=str)
    return logs

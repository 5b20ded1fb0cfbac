import os
from typing import Any, Literal, Optional, Union

import numpy as np
import numpy.typing as npt

from . import chance as chance
from ._thaus import (
    CampaignResult as CampaignResult,
    DiverKf as DiverKf,
    Plan as Plan,
    Planner as Planner,
    Problem as Problem,
    RobotEkf as RobotEkf,
    Scenario as Scenario,
    campaign as campaign,
    campaign_merge as campaign_merge,
)

__version__: str

def run(
    scenario: Union[Scenario, str, "os.PathLike[str]"],
    controller: Optional[str] = None,
    seed: Optional[int] = None,
    vehicle: Optional[Literal["coupled", "decoupled"]] = None,
) -> dict[str, dict[str, npt.NDArray[Any]]]:
    """One closed-loop run's logs: tables of arrays named as ``thaus run``'s CSV columns."""

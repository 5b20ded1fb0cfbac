from typing import Literal, Union

import numpy as np
import numpy.typing as npt

def kappa(
    delta: npt.ArrayLike,
    radius: npt.ArrayLike,
    cov: npt.ArrayLike,
    source: Literal["table", "small-object", "exact"] = "table",
) -> Union[float, npt.NDArray[np.float64]]: ...
def collision_probability(
    offset: npt.ArrayLike, radius: npt.ArrayLike, cov: npt.ArrayLike
) -> Union[float, npt.NDArray[np.float64]]: ...
def tighten(
    alpha: npt.ArrayLike, chi: npt.ArrayLike, cov: npt.ArrayLike, beta: float = 0.99
) -> Union[float, npt.NDArray[np.float64]]: ...

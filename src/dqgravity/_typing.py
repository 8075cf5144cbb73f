"""Array types used in signatures across the package (shapes are in each docstring)."""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["Array", "BoolArray", "IntArray"]

#: float64 array.
Array: TypeAlias = NDArray[np.float64]
#: int64 array: indices and joint-type codes.
IntArray: TypeAlias = NDArray[np.int64]
#: Boolean mask.
BoolArray: TypeAlias = NDArray[np.bool_]

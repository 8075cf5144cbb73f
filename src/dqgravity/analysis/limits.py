"""Joint ranges for sampling and search: one policy for every analysis.

The torque envelope, the torque sweep and the design of identification poses all sample
joint positions; they take their ranges from :func:`search_limits`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .._errors import InputError
from .._typing import Array
from ..model.joint_types import JOINT_PRISMATIC
from ..model.validate import as_number

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["search_limits"]


def search_limits(
    model: Model, joint_limits: Any = None, *, argument: str = "joint_limits"
) -> tuple[Array, Array]:
    """The ranges to search, ``(lower, upper)`` each (n,), finite.

    ``joint_limits`` is ``None`` (the model's limits), an array (n, 2) of
    ``(lower, upper)``, or a mapping ``{joint_name: (lower, upper)}`` overriding some.
    This is the one range policy of the library (torque envelope, sweep, pose design).
    An unlimited revolute or helical joint gets one turn: ``[-pi, pi]``, or ``2 pi`` from
    its one finite limit; efforts of revolute joints repeat every turn. A prismatic joint
    without a limit has no finite peak: :class:`InputError` asks for one.
    """
    lower = np.array(model.joint_lower, dtype=float)
    upper = np.array(model.joint_upper, dtype=float)
    pairs: list[tuple[int, Any]] = []
    if isinstance(joint_limits, Mapping):
        pairs = [(model.joint_index(str(name)), v) for name, v in joint_limits.items()]
    elif joint_limits is not None:
        try:
            table = np.asarray(joint_limits, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"{argument} must be numbers (lower, upper) per joint, got {joint_limits!r:.80}"
            ) from None
        if table.shape != (model.n, 2):
            raise InputError(
                f"{argument} must have {model.n} rows (lower, upper), one per joint of "
                f"{model.name!r}: shape ({model.n}, 2), got shape {table.shape}"
            )
        pairs = list(enumerate(table))
    for i, value in pairs:
        name = model.joint_names[i]
        try:
            lo, hi = value
        except (TypeError, ValueError):
            raise InputError(
                f"{argument} for joint {name!r} must be (lower, upper), got {value!r}"
            ) from None
        lower[i] = as_number(lo, f"lower limit of joint {name!r}")
        upper[i] = as_number(hi, f"upper limit of joint {name!r}")
        if lower[i] > upper[i]:
            raise InputError(
                f"joint {name!r}: lower limit {float(lower[i])!r} > upper limit "
                f"{float(upper[i])!r}; limits need lower <= upper"
            )
    for i in range(model.n):
        lo, hi = lower[i], upper[i]
        if math.isfinite(lo) and math.isfinite(hi):
            continue
        if model.joint_type[i] == JOINT_PRISMATIC:
            raise InputError(
                f"prismatic joint {model.joint_names[i]!r} has the range [{lo}, {hi}] m: "
                f"no finite range to sample; give {argument} for it"
            )
        if not math.isfinite(lo) and not math.isfinite(hi):
            lower[i], upper[i] = -math.pi, math.pi
        elif math.isfinite(hi):
            lower[i] = hi - 2 * math.pi
        else:
            upper[i] = lo + 2 * math.pi
    return lower, upper

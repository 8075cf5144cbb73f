# Types of the compiled core (src/dqgravity/fast/csrc/module.c).
from typing import Any, final

PLAN_COLUMNS: int
#: {name: (start, stop)} of the plan columns the C side reads (dqgravity.fast.plan.PLAN_LAYOUT)
PLAN_LAYOUT: dict[str, tuple[int, int]]
LANES: int
LANES_MAX_JOINTS: int
PARALLEL_MIN_WORK: int
MAX_THREADS: int
THREADING: str
SINCOS_RANGE: float

# plan: a Plan (checked once, when made) or a float64 array (n + 1, PLAN_COLUMNS), checked
# at every call.
def gravity(plan: Any, g0: Any, q: Any, out: Any, threads: int, /) -> int: ...
def passes(plan: Any, g0: Any, q: Any, out: Any, centroids: Any, local_gravity: Any, /) -> int: ...
def sincos(x: float, /) -> tuple[float, float]: ...
def simd_target() -> str: ...

@final
class Plan:
    """An immutable, checked copy of a plan; Plan(p) of a Plan p is p itself. A read-only
    float64 buffer (n + 1, PLAN_COLUMNS). With limits (2, n), the lowest and highest joint
    positions, a Kernel call hands q outside them to _general."""

    def __new__(cls, plan: Any, limits: Any = None, /) -> Plan: ...
    @property
    def n(self) -> int: ...
    @property
    def has_limits(self) -> bool: ...

class Kernel:
    @property
    def plan(self) -> Plan | None: ...
    @property
    def threads(self) -> int: ...
    @property
    def _state(self) -> Any: ...
    # the plan and the state (None: none) replaced together; _general(q, out, state) gets
    # the state a call started with, _general(q, out) a kernel without one
    def _set_plan(self, plan: Any, state: Any = None, /) -> None: ...
    def _set_threads(self, threads: int, /) -> None: ...
    def _general(self, q: Any, out: Any, /, *state: Any) -> Any: ...
    # out None: a new float64 array for an ndarray q on the fast path, else _general(q, None)
    def __call__(self, q: Any, out: Any = None) -> Any: ...

# The dynamics (src/dqgravity/fast/csrc/dynmodule.c, dynamics.c).
DYNAMICS_COLUMNS: int
#: {name: (start, stop)} of the dynamics plan's columns (dqgravity.fast.dynamics.DYNAMICS_LAYOUT)
DYNAMICS_LAYOUT: dict[str, tuple[int, int]]
LINK_COLUMNS: int
LINK_LAYOUT: dict[str, tuple[int, int]]
DYNAMICS_PARALLEL_MIN_WORK: int

@final
class DynamicsPlan:
    """An immutable, checked copy of a dynamics plan (n + 1, DYNAMICS_COLUMNS) and its
    links (L, LINK_COLUMNS), with the joint limits (2, n) or None."""

    def __new__(cls, plan: Any, links: Any, limits: Any, /) -> DynamicsPlan: ...
    @property
    def n(self) -> int: ...
    @property
    def n_links(self) -> int: ...
    @property
    def g0(self) -> tuple[float, float, float]: ...

# the hot paths: a new array, or None for anything they do not take
def rnea(plan: DynamicsPlan, q: Any, qd: Any, qdd: Any, threads: int, /) -> Any: ...
def crba(plan: DynamicsPlan, q: Any, threads: int, /) -> Any: ...

# kind 0 efforts (N, n), 1 mass matrices (N, n, n), 2 regressors (N, n, 10 L), into out
def dynamics(
    kind: int, plan: DynamicsPlan, g0: Any, q: Any, qd: Any, qdd: Any, out: Any, threads: int, /
) -> int: ...

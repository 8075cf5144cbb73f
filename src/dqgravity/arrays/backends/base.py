"""The backend seam: what the level passes ask of an array library, and the generic answer.

:mod:`dqgravity.arrays.api` and :mod:`dqgravity.arrays.passes` use a namespace ``xp`` only
for the array API standard's arithmetic (elementwise operations, ``sin``/``cos``,
``reshape``, ``concat``, ``stack``, ``sum``); everything in which libraries differ goes
through one :class:`Backend`, the adapter of that library:

- :meth:`Backend.eager`: a context in which the model's constants are made as concrete
  arrays even inside a trace (so that they can be kept between calls);
- :meth:`Backend.device`: the device to make new arrays on, like a given one;
- :meth:`Backend.use_scan`: whether the passes run as one :meth:`Backend.scan` over the
  padded layout, or as a Python loop over the compact layout;
- :meth:`Backend.all_slots_motion`: whether the joint transforms are computed over all
  slots at once, or level by level;
- :meth:`Backend.contiguous`: rows of the slot axis made contiguous in memory;
- :meth:`Backend.gather`, :meth:`Backend.segment_sum`, :meth:`Backend.scan`: the three
  structural operations of the passes (parents' values, children's sums, a loop over the
  levels).

This class is the adapter of any array API library (``array_api_strict``, NumPy through
``array_api_compat``, ...); :mod:`.jax` and :mod:`.torch` override what their libraries do
differently, and :func:`dqgravity.arrays.backends.backend_for` picks one by the
namespace's library.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..levels import Layout, Levels

__all__ = ["Backend", "ScanStep", "leaves", "tree_map"]

#: A step of :meth:`Backend.scan`: ``(carry, x) -> (carry, y)``, each a tree of arrays.
ScanStep = Callable[[Any, Any], tuple[Any, Any]]


def tree_map(f: Callable[..., Any], *trees: Any) -> Any:
    """``f`` applied leaf by leaf to trees of tuples and lists (of arrays or None)."""
    first = trees[0]
    if isinstance(first, (tuple, list)):
        out = [tree_map(f, *parts) for parts in zip(*trees, strict=True)]
        return type(first)(out)
    if first is None:
        return None
    return f(*trees)


def leaves(tree: Any) -> list[Any]:
    """The arrays of a tree of tuples and lists, depth first."""
    if isinstance(tree, (tuple, list)):
        return [leaf for part in tree for leaf in leaves(part)]
    return [] if tree is None else [tree]


class Backend:
    """The adapter of a generic array API namespace ``xp``; see the module docstring."""

    #: The library this adapter serves (the key of :func:`~dqgravity.arrays.backends.register`).
    library = "generic"

    def __init__(self, xp: ModuleType) -> None:
        self.xp = xp

    @property
    def key(self) -> tuple[str, str, str]:
        """What kept constants are filed under: the namespace and this adapter's class."""
        kind = type(self)
        return (self.xp.__name__, kind.__module__, kind.__qualname__)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.xp.__name__})"

    # -- arrays -------------------------------------------------------------------------

    def eager(self) -> contextlib.AbstractContextManager[None]:
        """A context in which new arrays are concrete, even inside a trace."""
        return contextlib.nullcontext()

    def device(self, x: Any) -> Any:
        """The device on which to make arrays that meet ``x``."""
        import array_api_compat

        return array_api_compat.device(x)

    def contiguous(self, x: Any) -> Any:
        """``x`` with its rows (the slot axis) contiguous in memory, where that matters."""
        return x

    # -- the structure of the passes ----------------------------------------------------

    def use_scan(self, q: Any, levels: Levels) -> bool:
        """Whether the passes for ``q`` (..., n) run as one :meth:`scan` over the padded
        layout (else a Python loop over the compact layout, which a library without a
        compiled loop runs faster)."""
        return False

    def all_slots_motion(self, layout: Layout) -> bool:
        """Whether the loop over ``layout`` takes the joint transforms made over all slots at
        once (else level by level, each level's small products staying small: faster in
        an eager library)."""
        return False

    def gather(self, x: Any, index: Any) -> Any:
        """Rows ``x[index]`` of the first axis, ``index`` an integer array of ``xp``."""
        return self.xp.take(x, index, axis=0)

    def segment_sum(self, x: Any, index: Any, k: int) -> Any:
        """Sums of ``k`` consecutive rows of ``x[index]`` with one zero row appended to ``x``
        (index ``len(x)`` reads zero): ``(len(index) // k, *x.shape[1:])``."""
        xp = self.xp
        padded = xp.concat([x, xp.zeros_like(x[:1, ...])], axis=0)
        picked = self.gather(padded, index)
        if k == 1:
            return picked
        rows = picked.shape[0] // k
        return xp.sum(xp.reshape(picked, (rows, k, *picked.shape[1:])), axis=1)

    def scan(self, step: ScanStep, init: Any, xs: Any, *, reverse: bool = False) -> tuple[Any, Any]:
        """``jax.lax.scan`` semantics: ``carry, y = step(carry, x)`` for each ``x`` along the
        first axis of the trees ``xs`` (last to first with ``reverse``); the final carry and
        the ``y`` stacked along a first axis in the order of ``xs``. Here a Python loop."""
        count = leaves(xs)[0].shape[0]
        order = range(count - 1, -1, -1) if reverse else range(count)
        carry, ys = init, []
        for i in order:
            carry, y = step(carry, tree_map(lambda v, i=i: v[i, ...], xs))
            ys.append(y)
        if reverse:
            ys.reverse()
        return carry, tree_map(lambda *v: self.xp.stack(list(v), axis=0), *ys)

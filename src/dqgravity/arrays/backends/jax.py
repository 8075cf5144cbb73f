"""The JAX adapter: constants made outside the trace, ``jax.lax.scan`` over deep trees.

- :meth:`JaxBackend.eager` is ``jax.ensure_compile_time_eval``: the constants made on a
  model's first call under ``jit`` are concrete arrays, kept for the next calls;
- a traced array has no device to read (:meth:`JaxBackend.device` gives None, the default);
- the passes run as one ``jax.lax.scan`` over the padded layout for trees at least
  :data:`SCAN_DEPTH` levels deep, and for one configuration of a chain under ``jit``
  (:meth:`JaxBackend.use_scan`);
- the joint transforms are computed over all slots at once (XLA keeps each ``R_i`` in one
  buffer and runs that faster than level-sized pieces).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..._dispatch import is_traced
from .base import Backend

if TYPE_CHECKING:
    from ..levels import Levels

__all__ = ["SCAN_DEPTH", "JaxBackend"]

#: JAX runs the passes as one ``jax.lax.scan`` over the levels for trees at least this many
#: levels deep (a loop over fewer levels traces fast and runs faster).
SCAN_DEPTH = 24


class JaxBackend(Backend):
    """The adapter of ``jax.numpy``."""

    library = "jax"
    all_slots_motion = True

    def eager(self) -> contextlib.AbstractContextManager[None]:
        import jax

        context: contextlib.AbstractContextManager[None] = jax.ensure_compile_time_eval()
        return context

    def device(self, x: Any) -> Any:
        return None if is_traced(x) else super().device(x)

    def use_scan(self, q: Any, levels: Levels) -> bool:
        """For trees at least :data:`SCAN_DEPTH` deep (the trace stays small), and for one
        configuration of a chain traced by ``jit`` (a compiled loop of small steps costs
        less than the unrolled levels, which XLA fuses into a few kernels that each
        recompute the chain above them; measured on a UR5, 10 us against 25 us a call). A
        branching tree's scan gathers at every step and runs slower than its unrolled
        levels, and so does a batch (``vmap`` included: its tracer is a ``BatchTracer``),
        whose every step is wide."""
        depth = levels.depth
        if depth >= SCAN_DEPTH:
            return True
        if depth < 2 or q.ndim != 1 or not is_traced(q) or levels.padded.width != 1:
            return False
        return type(q).__name__ != "BatchTracer"

    def scan(
        self,
        step: Callable[[Any, Any], tuple[Any, Any]],
        init: Any,
        xs: Any,
        *,
        reverse: bool = False,
    ) -> tuple[Any, Any]:
        from jax import lax

        carry, ys = lax.scan(step, init, xs, reverse=reverse)
        return carry, ys

"""The JAX adapter: constants made outside the trace, ``jax.lax.scan`` over deep trees.

- :meth:`JaxBackend.eager` is ``jax.ensure_compile_time_eval``: the constants made on a
  model's first call under ``jit`` are concrete arrays, kept for the next calls;
- a traced array has no device to read (:meth:`JaxBackend.device` gives None, the default);
- the passes run as one ``jax.lax.scan`` over the padded layout for trees at least
  :data:`SCAN_DEPTH` levels deep, and for one configuration of a chain under ``jit``
  (:meth:`JaxBackend.use_scan`);
- the joint transforms of a tree that is nearly a chain (fewer than
  :data:`ALL_SLOTS_WIDTH` joints a level on average) are computed over all slots at once:
  XLA keeps each ``R_i`` in one buffer and runs that faster than one-joint pieces; a
  wider tree's are made level by level (:meth:`JaxBackend.all_slots_motion`).
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING, Any

from ..._dispatch import is_traced
from .base import Backend, ScanStep

if TYPE_CHECKING:
    from ..levels import Layout, Levels

__all__ = ["ALL_SLOTS_WIDTH", "SCAN_DEPTH", "JaxBackend"]

#: JAX runs the passes as one ``jax.lax.scan`` over the levels for trees at least this many
#: levels deep (a loop over fewer levels traces fast and runs faster).
SCAN_DEPTH = 24
#: Below this many joints a level on average, the joint transforms are made over all slots.
ALL_SLOTS_WIDTH = 2.0


class JaxBackend(Backend):
    """The adapter of ``jax.numpy``."""

    library = "jax"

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

    def all_slots_motion(self, layout: Layout) -> bool:
        """For a tree nearly a chain: ``S / D < ALL_SLOTS_WIDTH`` (measured with
        ``jit(vmap)`` batches of 20,000 in float64: UR5 0.44 against 2.1 us a configuration,
        Panda 2.6 against 3.5 us, both faster over all slots; Talos 3.8 against 8.8 us, full
        model, and 5.2 against 11.4 us, reduced, both faster level by level)."""
        return layout.slots < ALL_SLOTS_WIDTH * max(layout.depth, 1)

    def scan(self, step: ScanStep, init: Any, xs: Any, *, reverse: bool = False) -> tuple[Any, Any]:
        from jax import lax

        carry, ys = lax.scan(step, init, xs, reverse=reverse)
        return carry, ys

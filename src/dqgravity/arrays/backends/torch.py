"""The PyTorch adapter (``array_api_compat.torch``): rows made contiguous before the passes.

The level passes slice ``q`` and its sines level by level along the slot axis; PyTorch
runs those small products faster when each level's rows are one block of memory, so
:meth:`TorchBackend.contiguous` copies a transposed ``q`` once. Everything else (gathers,
segment sums, a Python loop over the levels) is the generic array API's; ``torch.compile``
and ``torch.func`` trace through it.
"""

from __future__ import annotations

from typing import Any

from .base import Backend

__all__ = ["TorchBackend"]


class TorchBackend(Backend):
    """The adapter of PyTorch tensors."""

    library = "torch"

    def contiguous(self, x: Any) -> Any:
        return x.contiguous()

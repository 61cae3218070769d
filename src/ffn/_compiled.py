"""Calling numba kernels without numba's dispatch (ffn.control.kernels, ffn.sim.fused)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["entry"]


def entry(kernel: Any) -> Callable[..., Any]:
    """The compiled function of ``kernel``'s one signature, called without numba's dispatch.

    Numba's dispatcher resolves the argument types at every call (about as long as one NumPy
    operation); the entry point skips that and unboxes the arguments as the signature says.
    It does not check them: only the project's own steps call these, on arrays they made or
    checked (float64 arrays of the right length).
    """
    (signature,) = kernel.signatures
    return kernel.overloads[signature].entry_point

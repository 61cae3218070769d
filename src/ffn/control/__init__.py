"""Control laws that run on top of the servo."""

from ffn.control.forcefree import LAWS, ForceFreeController

__all__ = ["LAWS", "ForceFreeController"]

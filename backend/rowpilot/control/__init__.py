"""Controllers shared by the behaviours: P and PI in the paper's form."""

from rowpilot.control.pid import PController, PIController

__all__ = ["PController", "PIController"]

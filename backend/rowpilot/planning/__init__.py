"""Deliberate layer: what to drive over a field."""

from rowpilot.planning.passes import Pass, PassPlan, opposite, plan_passes

__all__ = ["Pass", "PassPlan", "opposite", "plan_passes"]

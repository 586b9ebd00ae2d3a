"""Task-weight schedulers that run alongside the IK loop."""

from .fps import FpsScheduler, FpsSettings, WeightChange

__all__ = ["FpsScheduler", "FpsSettings", "WeightChange"]

"""Linear stability of the squeal loop about steady rolling (:func:`linear_stability`)."""

from .linear import LINEAR_MODELS, LinearStability, WheelMode, linear_stability

__all__ = ["LINEAR_MODELS", "LinearStability", "WheelMode", "linear_stability"]

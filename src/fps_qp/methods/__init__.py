"""Differential IK methods by name: ``wln`` (Eq. 22 closed form, Eq. 19 as a QP), ``fps``
(WLN with the Alg. 5 weight scheduler), ``ggpm`` (Eq. 23), ``clik`` (Eq. 28).

The method classes register themselves by name (:mod:`.registry`); the built-in ones are
imported on the first look-up.
"""

from .base import Method
from .registry import get_method, method_names, register_method

__all__ = ["Method", "get_method", "method_names", "register_method"]

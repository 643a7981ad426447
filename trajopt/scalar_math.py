"""The array-module interface of the force laws (numpy / casadi names) on Python floats.

The laws of :mod:`trajopt.dynamics.forces` and :mod:`trajopt.sim.contact` are written once for
an array module `xp`; the simulator's right-hand side evaluates them on Python floats, where
this namespace is several times faster than numpy's scalar path, and the compiled simulator
on CasADi expressions (`xp=casadi`). `if_else(c, a, b)` is CasADi's (both sides evaluated).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

SCALAR_MATH = SimpleNamespace(
    fmax=max,
    fmin=min,
    sign=lambda x: float((x > 0.0) - (x < 0.0)),
    exp=math.exp,
    log1p=math.log1p,
    fabs=abs,
    tanh=math.tanh,
    if_else=lambda condition, if_true, if_false: if_true if condition else if_false,
)

# Copyright 2026 The gear_vib_sim Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
A reference solution of the gear model by ``scipy.integrate.solve_ivp``.

Used by the tests and benchmarks to check the propagation scheme: the nonlinear equations
(Eqs. 21-22, :meth:`.equations.GearDynamics.rhs`) integrated by an adaptive Runge-Kutta
method, restarted at every discontinuity of the mesh stiffness and friction.

Pure module: no ROS import.
"""
from __future__ import annotations

import math

import numpy as np

from .equations import GearDynamics, NX, SIDE, TWO_PI

__all__ = ['solve_reference']


def solve_reference(dyn: GearDynamics, x0: np.ndarray, phase0: float, times: np.ndarray,
                    method: str = 'DOP853', rtol: float = 1e-10,
                    restart_at_discontinuities: bool = True):
    """
    Integrate the nonlinear model (Eqs. 21-22) with ``scipy.integrate.solve_ivp``.

    Integrate the nonlinear model (Eqs. 21-22, :meth:`GearDynamics.rhs`) with
    ``scipy.integrate.solve_ivp`` from state ``x0`` (12,) at time 0 and nominal pinion
    angle ``phase0``.  Returns (states at ``times`` (n, 12), number of RHS evaluations).

    ``dyn.drive_torque_ff`` must hold T0 (set by :class:`PeriodicModel`).  With
    ``restart_at_discontinuities`` the integration restarts at every tooth entry, exit and
    pitch-point crossing and the right-hand side is evaluated inside the current stretch
    (a sample on a discontinuity takes the value after it); atol = rtol * state scale.
    """
    from scipy.integrate import solve_ivp
    times = np.asarray(times, dtype=float)
    t_end = float(times[-1])
    w = dyn.omega
    atol = rtol / dyn.scale
    if restart_at_discontinuities:
        disc = dyn.discontinuities()
        m0 = math.floor(phase0 / TWO_PI)
        revs = np.arange(m0, m0 + int(t_end * w / TWO_PI) + 3)
        bt = ((disc[None, :] + TWO_PI * revs[:, None]).ravel() - phase0) / w
        bounds = np.unique(np.concatenate([[0.0], bt[(bt > 1e-15) & (bt < t_end)], [t_end]]))
    else:
        bounds = np.array([0.0, t_end])
    out = np.empty((len(times), NX))
    x = np.asarray(x0, dtype=float).copy()
    nfev = 0
    for ta, tb in zip(bounds[:-1], bounds[1:]):
        lo, hi = phase0 + w * ta + SIDE, phase0 + w * tb - SIDE

        def fun(t, y, lo=lo, hi=hi):
            return dyn.rhs(min(max(phase0 + w * t, lo), hi), y)

        last = tb == bounds[-1]
        sel = (times >= ta) & ((times <= tb) if last else (times < tb))
        te = times[sel]
        te2 = te if len(te) and te[-1] >= tb else np.append(te, tb)
        sol = solve_ivp(fun, (ta, tb), x, method=method, rtol=rtol, atol=atol, t_eval=te2)
        if not sol.success:
            raise RuntimeError(sol.message)
        nfev += sol.nfev
        out[sel] = sol.y[:, :len(te)].T
        x = sol.y[:, -1]
    return out, nfev

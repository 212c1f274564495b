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
                    restart_at_discontinuities: bool = True, profile=None):
    """
    Integrate the nonlinear model (Eqs. 21-22) with ``scipy.integrate.solve_ivp``.

    Integrate the nonlinear model (Eqs. 21-22, :meth:`GearDynamics.rhs`) with
    ``scipy.integrate.solve_ivp`` from state ``x0`` (12,) at time 0 and nominal pinion
    angle ``phase0``.  Returns (states at ``times`` (n, 12), number of RHS evaluations).

    ``dyn.drive_torque_ff`` must hold T0 (set by :class:`PeriodicModel` or
    :class:`.stepping.SteppingModel`).  With ``restart_at_discontinuities`` the
    integration restarts at every tooth entry, exit and pitch-point crossing and the
    right-hand side is evaluated inside the current stretch (a sample on a discontinuity
    takes the value after it); atol = rtol * state scale.  ``profile`` (a
    :class:`.speed_profile.SpeedProfile` whose time 0 is this integration's): the nominal
    angle and acceleration follow it instead of the constant ``dyn.omega``
    (``phase0`` is then ignored).
    """
    from scipy.integrate import solve_ivp
    times = np.asarray(times, dtype=float)
    t_end = float(times[-1])
    if profile is None:
        w = dyn.omega

        def angle(t):
            return phase0 + w * np.asarray(t)

        def alpha(t):
            return 0.0
    else:
        def angle(t):
            return profile.angle(t)

        def alpha(t):
            return float(profile.alpha(t))
    atol = rtol / dyn.scale
    if restart_at_discontinuities:
        bounds = _discontinuity_times(dyn, angle, t_end, profile)
    else:
        bounds = np.array([0.0, t_end])
    out = np.empty((len(times), NX))
    x = np.asarray(x0, dtype=float).copy()
    nfev = 0
    for ta, tb in zip(bounds[:-1], bounds[1:]):
        lo, hi = float(angle(ta)) + SIDE, float(angle(tb)) - SIDE
        # inside a stretch the profile's acceleration is constant (its knots are bounds):
        # the nominal angle is the quadratic from ta, in plain floats (one call per RHS)
        phi_a, w_a = float(angle(ta)), float(dyn.omega if profile is None else
                                             profile.omega(ta))
        a_s = float(alpha(0.5 * (ta + tb)))

        def fun(t, y, lo=lo, hi=hi, ta=ta, phi_a=phi_a, w_a=w_a, a_s=a_s):
            dt = t - ta
            phi = phi_a + (w_a + 0.5 * a_s * dt) * dt
            return dyn.rhs(min(max(phi, lo), hi), y, a_s)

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


def _discontinuity_times(dyn: GearDynamics, angle, t_end: float, profile) -> np.ndarray:
    """
    Return the times at which the integration restarts.

    0, the times in (0, t_end) at which the nominal angle crosses a discontinuity (and the
    profile's knots), and t_end.
    """
    disc = dyn.discontinuities()
    grid = np.linspace(0.0, t_end, 20001)
    phi = np.asarray(angle(grid), dtype=float)
    revs = np.arange(math.floor(phi[0] / TWO_PI), math.floor(phi[-1] / TWO_PI) + 2)
    targets = (disc[None, :] + TWO_PI * revs[:, None]).ravel()
    targets = targets[(targets > phi[0]) & (targets < phi[-1])]
    t = np.interp(targets, phi, grid)
    for _ in range(30):                  # Newton on the monotone angle
        w = (np.asarray(angle(t + 1e-7)) - np.asarray(angle(t - 1e-7))) / 2e-7
        t = t - (np.asarray(angle(t)) - targets) / w
    extra = []
    if profile is not None:
        extra = [k for k in profile.knots[0] if 0.0 < k < t_end]
    bt = np.concatenate([t, extra])
    return np.unique(np.concatenate([[0.0], bt[(bt > 1e-15) & (bt < t_end)], [t_end]]))

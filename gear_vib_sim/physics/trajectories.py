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
Trajectories over part of a revolution: the linear model, and contact loss.

A revolution that starts off the periodic orbit (a transient after a parameter change) is
followed by :func:`linear_track` as long as the mesh force stays non-negative (the linear
time-varying model of Eqs. 21-22 holds).  When the force would go negative (contact loss:
``N < 0`` predicted anywhere on the grid of the revolution) :func:`nonlinear_track`
integrates the true nonlinear equations piecewise: the same contact propagators, a
free-flight propagator while the teeth are apart, and each switching instant located on
the cubic Hermite interpolant of the state.

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .equations import channel_rows, NX, SEARCH, SIDE, SNAP, state_channels, state_derivative
from .propagation import PeriodicModel

__all__ = ['Track', 'linear_track', 'nonlinear_track']


@dataclass
class Track:
    """
    A trajectory as pieces between phases ``phi`` (n + 1).

    States at the ends ``z`` (n + 1, 13), a contact flag per piece and one-sided mesh
    terms at both piece ends.
    """

    phi: np.ndarray
    z: np.ndarray
    contact: np.ndarray
    terms_l: np.ndarray
    terms_r: np.ndarray

    def state(self, model: PeriodicModel, phase: float) -> np.ndarray:
        """Exact state at a phase: propagate from the start of its piece in its mode."""
        j = int(np.clip(np.searchsorted(self.phi, phase + SEARCH, side='right') - 1,
                        0, len(self.contact) - 1))
        return model.propagate(self.z[j], self.phi[j], phase, bool(self.contact[j]))

    def evaluate(self, model: PeriodicModel, phase: np.ndarray, channels) -> np.ndarray:
        """
        Return the channels (n_ch, n) at sample phases.

        Cubic Hermite of the state with the exact derivatives at the piece ends, then the
        output rows at each sample's phase.
        """
        dyn, t0 = model.dyn, model.drive_torque
        n = len(self.contact)
        j = np.clip(np.searchsorted(self.phi, phase + SEARCH, side='right') - 1, 0, n - 1)
        d0 = state_derivative(dyn, self.terms_l, self.z[:-1], self.contact, t0)
        d1 = state_derivative(dyn, self.terms_r, self.z[1:], self.contact, t0)
        dphi = np.diff(self.phi)
        h = (dphi / dyn.omega)[j, None]
        u = ((phase - self.phi[j]) / np.where(dphi > 0, dphi, 1.0)[j])[:, None]
        u2, u3 = u * u, u * u * u
        z = ((2 * u3 - 3 * u2 + 1) * self.z[j] + (u3 - 2 * u2 + u) * h * d0[j]
             + (3 * u2 - 2 * u3) * self.z[j + 1] + (u3 - u2) * h * d1[j])
        terms = dyn.mesh_terms(phase + SIDE)
        force = np.einsum('nj,nj->n', dyn.mesh_force_row(terms), z)
        on = self.contact[j] & (force >= 0.0)
        a = dyn.system_matrix(terms, on, t0)
        rows = channel_rows(dyn, state_channels(channels), a, terms, on)
        return np.einsum('ncj,nj->cn', rows, z)


def linear_track(model: PeriodicModel, z0: np.ndarray, phi0: float):
    """
    Return the LTV trajectory to the end of the revolution, or None on contact loss.

    The LTV trajectory from z0 at phi0 to the end of the revolution, or None if the
    mesh force would go negative on the way (contact loss: use the nonlinear one).
    Returns (track, deviations at the nodes from the first full node on, its index).
    """
    i = model.interval_of(phi0)
    first = None
    if phi0 - model.nodes[i] > SNAP:            # start inside interval i
        z1 = model.propagate(z0, phi0, model.nodes[i + 1])
        tl = model.dyn.mesh_terms(np.array([phi0 + SIDE]))
        first = (phi0, z0, z1, tl[0])
        if float(model.dyn.mesh_force_row(tl[0]) @ z0) < 0 or float(model.nrow_r[i] @ z1) < 0:
            return None
        i += 1
        e = z1[:NX] - model.z[i, :NX]
    else:
        e = z0[:NX] - model.z[i, :NX]
    en = model.transient_nodes(e, i)                       # (K - i + 1, 12)
    zn = model.z[i:].copy()
    zn[:, :NX] += en
    fl = np.einsum('kj,kj->k', model.nrow_l[i:], zn[:-1])
    fr = np.einsum('kj,kj->k', model.nrow_r[i:], zn[1:])
    if len(fl) and min(fl.min(), fr.min()) < 0.0:
        return None
    phi = model.nodes[i:]
    tl, tr = model.terms_l[i:], model.terms_r[i:]
    if first is not None:
        phi = np.concatenate([[first[0]], phi])
        zn = np.concatenate([first[1][None], zn])
        tl = np.concatenate([first[3][None], tl])
        tr = np.concatenate([model.terms_r[i - 1][None], tr])
    track = Track(phi, zn, np.ones(len(phi) - 1, dtype=bool), tl, tr)
    return track, en, i


def nonlinear_track(model: PeriodicModel, z0: np.ndarray, phi_start: float) -> Track:
    """
    Integrate the nonlinear model from phi_start to the end of the revolution.

    Integrate the nonlinear model (N = max(0, k delta + cm delta')) from phi_start to
    the end of the revolution.

    Teeth in contact: the interval propagators of the model; teeth apart: the free
    propagator.  A switch is located by bisection on the cubic Hermite interpolant of the
    state (root of k delta + cm delta'); the state there is then propagated exactly and the
    rest of the interval restarts in the new mode.  A contact-loss excursion shorter than
    one grid interval can be missed.
    """
    dyn, t0 = model.dyn, model.drive_torque
    nodes = model.nodes
    phis, zs, modes, tls, trs = [phi_start], [z0.copy()], [], [], []
    i = model.interval_of(phi_start)
    z = z0.copy()
    phi = phi_start
    frow = dyn.mesh_force_row
    while i < model.n_int:
        b = nodes[i + 1]
        inside = phi - nodes[i] > SNAP
        tl = dyn.mesh_terms(phi + SIDE) if inside else model.terms_l[i]
        tr = model.terms_r[i]
        nl = frow(tl) if inside else model.nrow_l[i]
        nr = model.nrow_r[i]
        contact = float(nl @ z) > 0.0
        a = phi
        for _ in range(6):                    # at most a few switches in one interval
            if contact and not inside and a == phi:
                z1 = model.phi[i] @ z
            else:
                z1 = model.propagate(z, a, b, contact)
            f1 = float(nr @ z1)
            if (f1 >= 0.0) == contact or b - a <= 4 * SNAP:
                break
            d0 = state_derivative(dyn, tl[None], z[None], [contact], t0)[0]
            d1 = state_derivative(dyn, tr[None], z1[None], [contact], t0)[0]
            h = (b - a) / dyn.omega
            lo, hi = 0.0, 1.0
            for _ in range(48):
                u = 0.5 * (lo + hi)
                zu = ((2 * u ** 3 - 3 * u ** 2 + 1) * z + (u ** 3 - 2 * u ** 2 + u) * h * d0
                      + (3 * u ** 2 - 2 * u ** 3) * z1 + (u ** 3 - u ** 2) * h * d1)
                if (float(((1 - u) * nl + u * nr) @ zu) > 0.0) == contact:
                    lo = u
                else:
                    hi = u
            ae = a + hi * (b - a)
            ze = model.propagate(z, a, ae, contact)          # exact state at the switch
            te = dyn.mesh_terms(ae)
            phis.append(ae)
            zs.append(ze)
            modes.append(contact)
            tls.append(tl)
            trs.append(te)
            z, a, tl, nl = ze, ae, te, frow(te)
            contact = not contact
        phis.append(b)
        zs.append(z1)
        modes.append(contact)
        tls.append(tl)
        trs.append(tr)
        z, phi = z1, b
        i += 1
    return Track(np.array(phis), np.array(zs), np.array(modes, dtype=bool),
                 np.array(tls), np.array(trs))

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
The streaming simulator: the gear model sample by sample, changes while it runs.

:class:`Simulator` produces the model's channels (:data:`.equations.CHANNELS`) at the
sample rate, in chunks of any length, from the periodic steady state of one operating
point (:class:`.propagation.PeriodicModel`).  A parameter change is prepared (the
expensive build, off the caller's thread if it likes) and applied at the next sample with
the state carried over: the new periodic orbit plus a homogeneous transient, propagated
with the interval propagators and dropped once negligible (about 1 s, the controller mode).
A revolution with a transient or with contact loss is computed as one block
(:mod:`.trajectories`); every decision is taken per revolution (never per chunk), so the
output does not depend on how it is chunked.  Deviations from the periodic orbit
(transients, contact loss) are added unfiltered by the anti-alias filter; noise comes
after the filter.

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .cost import MAX_SUBSTEPS, plan
from .equations import CHANNELS, GearDynamics, NQ, NX, SEARCH, state_channels, TWO_PI
from .params import check_value, ParameterError, resolve, SPECS
from .propagation import PeriodicModel, UnstableModel
from .speed_profile import parse_profile, RPM_TO_RAD_S, SpeedProfile
from .stepping import SteppingModel, SteppingStream
from .trajectories import linear_track, nonlinear_track, Track
from .validation import check_anti_alias, check_profile

__all__ = ['Simulator', 'Prepared', 'build_model']

_DROP = 1e-13        # relative size below which a transient is dropped


def build_model(values: Mapping[str, Any], state_channels: Sequence[str], sample_rate: float,
                phase_offset: float | None, steps_per_period: float,
                options: Mapping[str, Any] | None = None,
                budget: tuple[float, float] = (512.0, 4.0), changed=None):
    """
    Build the model of one set of parameters (module level, so a worker can run it).

    A :class:`PeriodicModel` (a tabulated revolution) when a constant speed's build fits
    ``budget`` = (build_memory_mb, build_time_s), else a :class:`SteppingModel`
    (:func:`.cost.plan`); the plan is kept as ``model.plan``.  ``changed``: the names of
    the parameters that changed, blamed when nothing fits.
    """
    check_anti_alias({'sample_rate_hz': sample_rate, **dict(values)})
    dyn = GearDynamics(values, **dict(options or {}))
    profile = values.get('speed_profile') or []
    how = plan(dyn.values, len(state_channels), sample_rate, budget[0], budget[1],
               stepping=bool(profile), dyn=dyn, steps_per_period=steps_per_period,
               changed=None if changed is None else set(changed))
    cutoff = float(dyn.values.get('anti_alias_cutoff_hz', 0.0))
    model = None
    if how.path == 'table':
        try:
            model = PeriodicModel(dyn, state_channels, sample_rate, phase_offset,
                                  steps_per_period, cutoff)
        except UnstableModel as err:
            # no stable periodic orbit (friction-driven or parametric instability): the
            # vibration grows until the teeth separate, a vibro-impact motion that only
            # stepping follows; refused only where stepping cannot keep real time
            if how.substeps > MAX_SUBSTEPS:
                names = sorted(changed or []) or ['friction_coeff']
                raise ParameterError(names[0], f'{err} (with {", ".join(names)} as given), '
                                               f'and stepped in time it would need '
                                               f'{how.substeps} steps per sample (at most '
                                               f'{MAX_SUBSTEPS} keep real time)')
            model = None
            how = replace(how, path='stepping', contact_loss=True, unstable=str(err),
                          substeps=MAX_SUBSTEPS)
            steps_per_period = max(steps_per_period,
                                   0.999 * MAX_SUBSTEPS * sample_rate / how.f_max_hz)
        if model is not None and model.min_force < 0.0 and how.substeps <= MAX_SUBSTEPS:
            # the teeth separate in the steady state: each revolution would be integrated
            # piecewise in Python (7 CPU s per simulated s at 9800 rpm); stepped instead,
            # with as many steps per sample as real time allows (the impacts make the
            # error grow with h^2: 0.4 CPU s per simulated s, docs/numerics.md)
            steps_per_period = max(steps_per_period,
                                   0.999 * MAX_SUBSTEPS * sample_rate / how.f_max_hz)
            how = replace(how, path='stepping', contact_loss=True, substeps=MAX_SUBSTEPS)
            model = None
    if model is None:
        rpm_max = max([float(values['pinion_speed_rpm'])] + [float(r) for r in profile[1::2]])
        model = SteppingModel(dyn, state_channels, sample_rate, cutoff, steps_per_period,
                              omega_max=rpm_max * RPM_TO_RAD_S)
    model.plan = how
    return model


@dataclass
class Prepared:
    """
    A validated operating point, ready for :meth:`Simulator.apply`.

    ``values``: all parameters after the change; ``base``: the parameters it was prepared
    from; ``changes``: the checked changes; ``model``: the new :class:`PeriodicModel` or
    :class:`SteppingModel`.
    """

    values: dict
    base: dict
    changes: dict
    model: Any
    channels: tuple[str, ...] | None = None     # a new channel set, or None (unchanged)


@dataclass
class _Block:
    """
    Samples of one revolution computed at once (a transient or contact loss).

    Samples [n0, n1) of revolution m computed at once (a transient or contact loss):
    channel data (n_ch, n1 - n0), the trajectory (or its start z0 at phi0, to build it
    when a state inside the block is asked for), the deviation at the next revolution.
    """

    n0: int
    n1: int
    m: int
    data: np.ndarray
    track: Track | None      # None: not needed yet (built from z0, phi0 on demand)
    e_next: np.ndarray
    z0: np.ndarray | None = None
    phi0: float = 0.0


class Simulator:
    """
    Streaming simulator of the 6-DOF model: :meth:`step` returns the next samples.

    ``values``: parameters (defaults: :mod:`gear_vib_sim.physics.params`); ``channels``: names from
    :data:`CHANNELS` to produce (None: all; 'time_s' is always there);
    ``steps_per_period``: grid resolution (:class:`PeriodicModel`); ``model_options``:
    passed to :class:`GearDynamics` (``mesh``, ``drive_damping_ratio``).

    The run starts at time 0, nominal pinion angle 0 (tooth 0 entering the mesh), in the
    periodic steady state.  The output does not depend on how it is chunked.
    """

    def __init__(self, values: Mapping[str, Any] | None = None,
                 channels: Sequence[str] | None = None, *, steps_per_period: float = 12.0,
                 build_memory_mb: float = 512.0, build_time_s: float = 4.0,
                 **model_options):
        self._values = resolve(values)
        self._budget = (float(build_memory_mb), float(build_time_s))
        self._stream: SteppingStream | None = None
        self._gear_offset = 0.0
        check_profile(self._values)
        self.channels = self._channel_list(channels)
        self._state_ch = state_channels(self.channels)
        self._options = model_options
        self._steps = steps_per_period
        self.sample_rate = self._values['sample_rate_hz']
        self._n = 0
        self._rev, self._checked, self._e, self._block = 0, -1, None, None
        model = self._build(self._values, 0.0)
        if isinstance(model, SteppingModel):
            self._model = model
            rpm = self._values['pinion_speed_rpm']
            self._stream = SteppingStream(model, model.static_state(0.0), 0, _profile_from(
                self._values['speed_profile'], 0.0, rpm, 0.0))
        else:
            self._set_model(model, n_anchor=0, theta=0.0, theta_gear=0.0)
        self._noise_cfg = None
        self._setup_noise()

    # -- public -----------------------------------------------------------------------
    @property
    def params(self) -> dict:
        """Return the parameter values in effect (a copy)."""
        return dict(self._values)

    @property
    def time_s(self) -> float:
        """Time of the next sample, s."""
        return self._n / self.sample_rate

    @property
    def samples(self) -> int:
        """Return the number of samples produced so far (index of the next one)."""
        return self._n

    @property
    def model(self) -> PeriodicModel:
        return self._model

    @property
    def state(self) -> np.ndarray:
        """
        State at the next sample.

        [q, q'] (12,); rotations as deviations from the nominal rotation (rad, rad/s), translations
        in m and m/s.
        """
        return self._state_now()[:NX].copy()

    @state.setter
    def state(self, x) -> None:
        """Continue from the given state at the next sample (tests, restarts)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (NX,) or not np.all(np.isfinite(x)):
            raise ParameterError('state', 'must be 12 finite numbers')
        z = np.concatenate([x, [1.0]])
        if self._stream is not None:
            s = self._stream
            self._stream = SteppingStream(self._model, z, self._n, s.profile,
                                          s.sensor_history())
            return
        self._restart(z)

    def set_budget(self, build_memory_mb: float, build_time_s: float) -> None:
        """Set the budgets that choose the path of the next builds (:func:`.cost.plan`)."""
        self._budget = (float(build_memory_mb), float(build_time_s))

    @property
    def profile_end_rpm(self) -> float:
        """Return the speed at which the running speed profile ends (rpm)."""
        s = self._stream
        return s.profile.rpm_end if s is not None else self._values['pinion_speed_rpm']

    def prepare(self, changes: Mapping[str, Any], build: Callable | None = None,
                channels: Sequence[str] | None = None) -> Prepared:
        """
        Validate ``changes`` and build the new operating point.

        The expensive part (mesh stiffness and propagators, 0.1-1 s), safe to run off the timer
        thread while :meth:`step` goes on.  Raises ParameterError and changes nothing on bad
        input.

        ``build(fn, *args)``: how to call :func:`build_model` (default: here); the
        simulator node passes one that runs it in a worker process, so that the build does
        not compete with publishing for the interpreter lock.
        """
        base = dict(self._values)
        checked = {}
        for name, value in dict(changes).items():
            checked[name] = check_value(name, value)
            spec = SPECS[name]
            if not spec.runtime and checked[name] != base[name]:
                raise ParameterError(name, f'cannot be changed at run time ({spec.why_fixed})')
        values = dict(base)
        values.update(checked)
        check_anti_alias(values)
        check_profile(values, set(checked))
        new_channels = None
        if channels is not None:
            new_channels = self._channel_list(channels)
            if new_channels == self.channels:
                new_channels = None
        if new_channels is None and all(values[k] == base[k] or k.startswith('noise_')
                                        for k in values):
            return Prepared(values, base, checked, self._model)
        if new_channels is not None:
            offset = self._offset if self._stream is None and self._aligned and (
                values['pinion_speed_rpm'] == base['pinion_speed_rpm']) else None
            return Prepared(values, base, checked,
                            self._build(values, offset, build, state_channels(new_channels)),
                            new_channels)
        offset = self._offset if (self._stream is None and self._aligned and
                                  values['pinion_speed_rpm'] == base['pinion_speed_rpm']
                                  ) else None
        return Prepared(values, base, checked, self._build(values, offset, build))

    @property
    def needs_realign(self) -> bool:
        """
        Return True when the model's grid is not on the samples.

        True when a revolution holds a whole number of samples but the model's grid is
        not on them (after a speed change: the samples' phase offset was not known when it
        was built).  :meth:`prepare_realign` builds the same operating point on the sample
        grid (exact sample tables, cheap transients).
        """
        return (self._stream is None and self._model.samples_per_rev is not None
                and not self._aligned)

    def prepare_realign(self, build: Callable | None = None) -> Prepared:
        """
        Return the current operating point rebuilt with its grid on the samples.

        The current operating point rebuilt with its grid on the samples (see
        :attr:`needs_realign`); apply it like any :class:`Prepared`.  The physics is the
        same, so the switch leaves only a numerical transient (~1e-6 of the signal).
        """
        values = dict(self._values)
        return Prepared(values, values, {}, self._build(values, self._offset, build))

    def apply(self, prepared: Prepared) -> None:
        """
        Switch to a prepared operating point at the next sample (cheap).

        The state is carried over: displacements, angles and the physical speeds stay
        continuous (after a speed change the speed controller pulls the pinion to the new
        nominal speed).  Raises ParameterError (and changes nothing) if the parameters changed
        since ``prepared`` was made: prepare again.
        """
        if prepared.base != self._values:
            raise ParameterError('prepared', 'stale: the parameters changed since prepare(); '
                                             'prepare the change again')
        old, new = self._model, prepared.model
        if new is old:
            self._values = prepared.values
            self._setup_noise()
            return
        n = self._n
        z = self._state_now()
        theta, omega = self._nominal_now()
        theta_g = self._nominal_gear(theta)
        history = _fir_history(self._stream, new)
        ratio = new.dyn.ratio
        if isinstance(new, SteppingModel):
            values = prepared.values
            if 'speed_profile' in prepared.changes or self._stream is None:
                # a new profile starts from the speed now; no profile is the constant
                # pinion_speed_rpm (the speed controller pulls the shaft to it)
                flat = values.get('speed_profile') or []
                rpm = omega / RPM_TO_RAD_S if flat else float(values['pinion_speed_rpm'])
                profile = _profile_from(flat, n / self.sample_rate, rpm, theta)
            else:                       # the profile in progress goes on
                profile = self._stream.profile
            omega_new = float(profile.omega(n / self.sample_rate))
        else:
            profile = None
            omega_new = new.dyn.omega
        z[NQ + 4] += omega - omega_new
        z[NQ + 5] += (omega - omega_new) * ratio
        self._values = prepared.values
        if prepared.channels is not None:
            self.channels = prepared.channels
            self._state_ch = state_channels(self.channels)
        if profile is not None:
            self._model = new
            self._gear_offset = theta_g - ratio * theta
            self._stream = SteppingStream(new, z, n, profile, history)
        else:
            self._stream = None
            self._set_model(new, n_anchor=n, theta=theta, theta_gear=theta_g)
            self._restart(z)
        self._setup_noise()

    def update(self, changes: Mapping[str, Any]) -> None:
        """:meth:`prepare` then :meth:`apply`."""
        self.apply(self.prepare(changes))

    def step(self, n: int) -> dict[str, np.ndarray]:
        """Return the next ``n`` samples: {channel: float64 array (n,)}, 'time_s' first."""
        n = int(n)
        if n < 0:
            raise ValueError('n must be >= 0')
        if self._stream is not None:
            return self._step_stream(n)
        out = np.empty((len(self._state_ch), n))
        pos = 0
        while pos < n:
            k = self._n
            m = int(self._rev_of(k))
            self._enter(m)
            b = self._block
            if b is not None and b.n0 <= k < b.n1:
                cnt = min(n - pos, b.n1 - k)
                out[:, pos:pos + cnt] = b.data[:, k - b.n0:k - b.n0 + cnt]
            else:                                   # periodic steady state: all in one go
                if self._e is not None or self._model.min_force < 0.0:
                    raise RuntimeError('internal: transient outside a block')
                cnt = n - pos
                self._periodic(out[:, pos:], k, cnt)
                self._rev = self._checked = int(self._rev_of(k + cnt - 1))
            pos += cnt
            self._n += cnt
        idx = np.arange(self._n - n, self._n)
        result = {'time_s': idx / self.sample_rate}
        for ci, c in enumerate(self._state_ch):
            result[c] = out[ci]
        self._add_nominal(result, idx)
        self._add_noise(result)
        return result

    @property
    def stepping(self) -> bool:
        """Return True while the model is stepped in time (no tabulated revolution)."""
        return self._stream is not None

    def restart_stepping(self) -> bool:
        """
        Start the stepped motion again from the quasi-static state at the next sample.

        What a diverging stream does (:meth:`_step_stream`), and what an owner can ask for:
        the speed profile goes on, the parameters stay.  False (nothing done) on the tabulated
        path.
        """
        s = self._stream
        if s is None:
            return False
        self._stream = SteppingStream(self._model, self._model.static_state(s.nominal()[0]),
                                      self._n, s.profile)
        return True

    @property
    def nominal_rpm(self) -> float:
        """
        Return the nominal pinion speed at the next sample (rpm; a profile's in effect).

        At a constant speed (and at the end of a profile) the parameter's value exactly.
        """
        s = self._stream
        if s is None or not s.profile.points:
            return float(self._values['pinion_speed_rpm'])
        if self.profile_done:
            return float(s.profile.rpm_end)
        return self._nominal_now()[1] / RPM_TO_RAD_S

    @property
    def profile_done(self) -> bool:
        """Return True once a running speed profile has reached its last point."""
        s = self._stream
        return (s is not None and bool(s.profile.points)
                and self._n / self.sample_rate >= s.profile.t_end)

    def _nominal_now(self) -> tuple[float, float]:
        """Nominal pinion angle (rad) and speed (rad/s) at the next sample."""
        if self._stream is not None:
            return self._stream.nominal()
        return float(self._theta(np.array([self._n]))[0]), self._model.dyn.omega

    def _nominal_gear(self, theta: float) -> float:
        if self._stream is not None:
            return self._gear_offset + self._model.dyn.ratio * theta
        return float(self._theta_gear(np.array([self._n]))[0])

    def _step_stream(self, n: int) -> dict[str, np.ndarray]:
        """
        :meth:`step` on the stepping path.

        A stream that diverges (:class:`UnstableModel`) starts again from the quasi-static
        state at the next sample, and the error is raised: no sample of it is returned.
        """
        try:
            data, phi, omega = self._stream.take(n)
        except UnstableModel:
            self.restart_stepping()
            raise
        idx = np.arange(self._n, self._n + n)
        self._n += n
        result = {'time_s': idx / self.sample_rate}
        for ci, c in enumerate(self._state_ch):
            result[c] = data[ci].copy()
        ratio = self._model.dyn.ratio
        if 'pinion_angle' in result:
            result['pinion_angle'] += phi
        if 'gear_angle' in result:
            result['gear_angle'] += self._gear_offset + ratio * phi
        if 'pinion_speed' in result:
            result['pinion_speed'] += omega
        if 'gear_speed' in result:
            result['gear_speed'] += omega * ratio
        self._add_noise(result)
        return result

    @staticmethod
    def _channel_list(channels: Sequence[str] | None) -> tuple[str, ...]:
        chans = list(CHANNELS if channels is None else channels)
        for c in chans:
            if c not in CHANNELS:
                raise ParameterError('channels', f'unknown channel {c!r}; known: '
                                                 f'{", ".join(CHANNELS)}')
        return tuple(dict.fromkeys(['time_s'] + chans))

    # -- internals: models and anchors --------------------------------------------------
    def _build(self, values, offset, build: Callable | None = None,
               state_ch: Sequence[str] | None = None):
        """
        Run build_model for this simulator's channels and grid.

        build_model for this simulator's channels and grid, through ``build(fn, *args)``
        if given (the node's worker process), else here.
        """
        before = self.__dict__.get('_values') or {}
        changed = sorted(k for k in values if k in before and values[k] != before[k])
        args = (values, list(self._state_ch if state_ch is None else state_ch),
                self.sample_rate, offset, self._steps, self._options, self._budget,
                changed or None)
        return build(build_model, *args) if build is not None else build_model(*args)

    def _set_model(self, model: PeriodicModel, n_anchor: int, theta: float,
                   theta_gear: float) -> None:
        self._model = model
        self._n_a, self._theta_a, self._theta_g_a = n_anchor, theta, theta_gear
        self._w_s = model.dyn.omega / self.sample_rate
        self._wg_s = self._w_s * model.dyn.ratio
        p = model.samples_per_rev
        self._table, self._aligned, self._offset = None, False, None
        self._table_raw = None
        if p is not None:
            m = math.floor((theta + SEARCH) / TWO_PI)
            ph = theta - TWO_PI * m
            j = int(math.floor((ph + SEARCH) / model.dphi_sample))
            off = max(ph - j * model.dphi_sample, 0.0)
            if j >= p:
                j, m = j - p, m + 1
            self._j_a, self._m_a, self._offset = j, m, off
            table = model.sample_tables(off)
            self._aligned = table is not None
            if table is None:
                table = model.hermite(off + model.dphi_sample * np.arange(p))
            self._table = self._table_raw = table
            if model.filtering:         # the sensor rows: the filtered periodic orbit
                self._table = table.copy()
                self._table[model.sensor_rows] = model.filtered_samples(off)
        else:
            if model.coef is None:
                model._build_hermite_tables()
            if model.filtering and model._fine is None:
                model._build_fine()

    def _theta(self, idx):
        return self._theta_a + self._w_s * (idx - self._n_a)

    def _theta_gear(self, idx):
        return self._theta_g_a + self._wg_s * (idx - self._n_a)

    def _rev_of(self, idx):
        """Revolution number of sample(s) idx."""
        p = self._model.samples_per_rev
        if p is not None:
            return self._m_a + (self._j_a + idx - self._n_a) // p
        return np.floor((self._theta(idx) + SEARCH) / TWO_PI).astype(np.int64)

    def _phase(self, idx):
        """Phase in the revolution (rad) of sample(s) idx."""
        p = self._model.samples_per_rev
        if p is not None:
            return ((self._j_a + idx - self._n_a) % p) * self._model.dphi_sample + self._offset
        th = self._theta(idx)
        return th - TWO_PI * np.floor((th + SEARCH) / TWO_PI)

    def _rev_end(self, m: int) -> int:
        """Index of the first sample of revolution m + 1."""
        p = self._model.samples_per_rev
        if p is not None:
            return self._n_a + (m + 1 - self._m_a) * p - self._j_a
        g = self._n_a + int(math.floor((TWO_PI * (m + 1) - self._theta_a) / self._w_s))
        while self._rev_of(g) > m:
            g -= 1
        while self._rev_of(g) <= m:
            g += 1
        return g

    # -- internals: transients and blocks ------------------------------------------------
    def _enter(self, m: int) -> None:
        """
        Bring the revolution bookkeeping to revolution m.

        A revolution with a transient or with contact loss is computed as one block when it
        is entered.
        """
        model = self._model
        while self._rev < m:
            b = self._block
            if b is not None and b.m == self._rev:
                self._e, self._block = b.e_next, None
            elif self._e is not None:
                self._e = model.monodromy @ self._e
            self._rev += 1
            self._drop_small()
        if self._checked < m:
            self._checked = m
            if self._block is None and (self._e is not None or model.min_force < 0.0):
                z0 = model.z[0].copy()
                if self._e is not None:
                    z0[:NX] += self._e
                self._make_block(z0, 0.0, self._rev_end(m - 1), m)

    def _drop_small(self) -> None:
        e = self._e
        if e is not None:
            sc = self._model.dyn.scale
            ref = float(np.linalg.norm(self._model.z[0, :NX] * sc)) + 1.0
            if float(np.linalg.norm(e * sc)) < _DROP * ref:
                self._e = None

    def _make_block(self, z0: np.ndarray, phi0: float, n0: int, m: int) -> None:
        model = self._model
        n1 = self._rev_end(m)
        idx = np.arange(n0, n1)
        if phi0 == 0.0 and self._aligned and model.transient_basis is not None:
            # a whole revolution on the sample grid: table + basis @ e, no propagation
            # (the cost of a transient revolution: one small matrix-vector product)
            e = z0[:NX] - model.z[0, :NX]
            if model.transient_keeps_contact(e):
                jj = (self._j_a + idx - self._n_a) % model.samples_per_rev
                data = self._table[:, jj] + (model.transient_basis @ e)[:, jj]
                self._block = _Block(n0, n1, m, data, None, model.monodromy @ e, z0, phi0)
                return
        phase = self._phase(idx) if len(idx) else np.zeros(0)
        res = linear_track(model, z0, phi0)
        point = True                # data are point samples of the whole trajectory
        if res is None:
            track = nonlinear_track(model, z0, phi0)
            data = track.evaluate(model, phase, self._state_ch)
            e_next = track.z[-1, :NX] - model.z[-1, :NX]
        else:
            track, en, i0 = res
            e_next = en[-1]
            if self._aligned and track.phi[0] == model.nodes[i0]:
                p = model.samples_per_rev
                jj = (self._j_a + idx - self._n_a) % p
                nodes = model.sample_node[jj] - i0
                data = self._table[:, jj] + np.einsum('clp,pl->cp', model.rows_h[:, :, jj],
                                                      en[nodes])
                point = False       # the filtered table plus the transient
            else:
                data = track.evaluate(model, phase, self._state_ch)
        if point and model.filtering and len(idx):
            # the periodic part filtered, the deviation from it (transient, contact loss)
            # as point samples: add filtered minus unfiltered periodic orbit
            rows = model.sensor_rows
            if self._table is not None:
                jj = (self._j_a + idx - self._n_a) % model.samples_per_rev
                data[rows] += self._table[rows][:, jj] - self._table_raw[rows][:, jj]
            else:
                data[rows] += (model.filtered(phase)
                               - model.hermite(phase, None, model._coef_sensor))
        self._block = _Block(n0, n1, m, data, track, e_next, z0, phi0)

    def _restart(self, z: np.ndarray) -> None:
        """
        Continue from state z (13,) at the next sample.

        The rest of this revolution is one block; its end state carries on as the transient
        of the next revolution.
        """
        n = self._n
        m = int(self._rev_of(n))
        self._rev, self._checked, self._e, self._block = m, m, None, None
        self._make_block(z, float(self._phase(n)), n, m)

    def _state_now(self) -> np.ndarray:
        if self._stream is not None:
            return self._stream.state()
        k = self._n
        self._enter(int(self._rev_of(k)))
        phase = float(self._phase(k))
        b = self._block
        if b is not None and b.n0 <= k < b.n1:
            if b.track is None:
                res = linear_track(self._model, b.z0, b.phi0)
                b.track = (res[0] if res is not None
                           else nonlinear_track(self._model, b.z0, b.phi0))
            return b.track.state(self._model, phase)
        return self._model.state_at(phase)

    # -- internals: output assembly -------------------------------------------------------
    def _periodic(self, out: np.ndarray, k: int, cnt: int) -> None:
        """Write samples k .. k+cnt of the periodic steady state into out (n_ch, cnt)."""
        if self._table is not None:
            p = self._model.samples_per_rev
            j0 = (self._j_a + k - self._n_a) % p
            tab = self._table
            if j0 + cnt <= p:
                out[:, :cnt] = tab[:, j0:j0 + cnt]
                return
            first = p - j0
            out[:, :first] = tab[:, j0:]
            full, rest = divmod(cnt - first, p)
            pos = first
            for _ in range(full):
                out[:, pos:pos + p] = tab
                pos += p
            out[:, pos:pos + rest] = tab[:, :rest]
            return
        self._model.output(self._phase(np.arange(k, k + cnt)), out[:, :cnt])

    def _add_nominal(self, result, idx) -> None:
        dyn = self._model.dyn
        if 'pinion_angle' in result:
            result['pinion_angle'] += self._theta(idx)
        if 'gear_angle' in result:
            result['gear_angle'] += self._theta_gear(idx)
        if 'pinion_speed' in result:
            result['pinion_speed'] += dyn.omega
        if 'gear_speed' in result:
            result['gear_speed'] += dyn.omega * dyn.ratio

    def _setup_noise(self) -> None:
        v = self._values
        cfg = (v['noise_seed'], v['noise_accel_mps2'], v['noise_disp_m'])
        if (self._noise_cfg is None or self._noise_cfg[0] != cfg[0]
                or set(self._rngs) != set(self._state_ch)):
            self._rngs = {c: np.random.default_rng([cfg[0], CHANNELS.index(c)])
                          for c in self._state_ch}
        self._noise_cfg = cfg

    def _add_noise(self, result) -> None:
        _, sa, sd = self._noise_cfg
        if sa == 0.0 and sd == 0.0:
            return
        for c in self._state_ch:
            sigma = sa if c.endswith('_accel') else sd if c.endswith('_disp') else 0.0
            if sigma > 0.0:
                result[c] += sigma * self._rngs[c].standard_normal(len(result[c]))


def _fir_history(stream: SteppingStream | None, new) -> np.ndarray | None:
    """
    Return what the anti-alias FIR of ``new`` sees before its first sample, or None.

    The step means of the running stream, when they are the same channels at the same step
    rate (else the new stream holds its first value, as a stream that starts does).
    """
    if stream is None or not isinstance(new, SteppingModel):
        return None
    old = stream.model
    if (old.substeps != new.substeps or old.sample_rate != new.sample_rate
            or [old.channels[i] for i in old.sensor_rows]
            != [new.channels[i] for i in new.sensor_rows]):
        return None
    return stream.sensor_history()


def _profile_from(flat, t_start: float, rpm_start: float, phi_start: float) -> SpeedProfile:
    """Return the profile starting at t_start (s) from rpm_start and the angle phi_start."""
    points = parse_profile(flat) if flat else []
    return SpeedProfile(float(t_start), float(rpm_start), tuple(points), float(phi_start))

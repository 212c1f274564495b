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
What a model costs to build and run, known before it is built, and the path that fits.

Two ways compute the same equations (:mod:`.equations`):

* ``'table'`` (:mod:`.propagation`): one pinion revolution tabulated at constant speed,
  then replayed.  Cheapest to run; its build needs memory and time in proportion to the
  grid intervals of a revolution, ``K ~ steps_per_period w_max / omega`` (w_max the highest
  natural frequency, omega the speed): 4692 intervals, 80 MB and 1 s at 2000 rpm, growing
  as 1 / speed (3 million samples a revolution at 1 rpm).
* ``'stepping'`` (:mod:`.stepping`): steps in time, any speed history, memory independent
  of the speed, about 10 % of a core at the default model; its steps per sample grow with
  w_max / sample rate.

:func:`plan` takes the table path when a constant speed's build fits the budgets
(``build_memory_mb``, ``build_time_s``), the stepping path otherwise or when a speed
profile runs, and raises :class:`ParameterError` when neither fits (the stepping path
would need more than :data:`MAX_SUBSTEPS` steps per sample: it would fall behind real
time), naming the parameter and, where it can, the nearest value that would build.

The table's coefficients were measured with ``tracemalloc`` and ``time.process_time`` on
builds between 250 and 2137 rpm, 1 to 18 channels, 25.6 to 102.4 kHz (12.3-21.9 KB and
0.15-0.18 ms per interval); they are rounded up, and a test checks that real builds stay
within the estimate.  With the anti-alias filter on, the build also sums the line
spectrum of the intervals a tooth event splits, one complex exponential per Gauss point
and shaft order up to the cut-off (56 ns each measured; bounded as 9 split intervals per
pinion tooth at 80 ns): negligible at the defaults, it dominates at low speed with many
teeth (200 teeth at 108 rpm: 9 s of a 9.5 s build).

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping

import numpy as np

from .equations import GearDynamics, TWO_PI
from .params import ParameterError
from .propagation import _gauss_points

__all__ = ['BuildPlan', 'plan', 'highest_frequency_hz', 'MAX_SUBSTEPS', 'check_deflection',
           'static_deflection_m']

MAX_SUBSTEPS = 8                   # stepping steps per sample beyond which it is too slow
MAX_DEFLECTION_MODULES = 1.0       # static mesh deflection at most this many modules
BYTES_PER_INTERVAL = 14e3          # table build peak, per grid interval ...
BYTES_PER_INTERVAL_CHANNEL = 700.0  # ... and per channel and interval
SECONDS_PER_INTERVAL = 2.5e-4      # table build time per interval (one core)
BASE_SECONDS = 0.3                 # mesh stiffness model and set-up
# the anti-alias filter's line spectrum: intervals split by a tooth entry, exit or pitch
# point (bound per pinion tooth), summed directly, one complex exponential per Gauss point
# and shaft order up to the cut-off
SPLIT_INTERVALS_PER_TOOTH = 9
SECONDS_PER_LINE_TERM = 8e-8
LINE_CHUNK_TERMS = 4e6             # the direct sum's chunk (16 B terms, twice held)


@dataclass(frozen=True)
class BuildPlan:
    """How a model is built and what it costs (estimates of the table path)."""

    path: str                      # 'table' or 'stepping'
    f_max_hz: float                # highest natural frequency
    intervals: int                 # table grid intervals of a revolution
    memory_mb: float               # table build peak
    build_s: float                 # table build time
    substeps: int                  # stepping steps per sample
    contact_loss: bool = False     # the tabulated orbit lost contact: stepped instead
    unstable: str = ''             # why the tabulated revolution has no stable orbit

    @property
    def reason(self) -> str:
        """Return one sentence on why this path."""
        if self.unstable:
            return (f'stepped in time ({self.substeps} steps per sample; {self.unstable}, '
                    f'so the vibration grows until the teeth separate, which only '
                    f'stepping follows)')
        if self.contact_loss:
            return (f'stepped in time ({self.substeps} steps per sample; the tabulated '
                    f'steady state loses tooth contact, which only stepping keeps in real '
                    f'time)')
        if self.path == 'table':
            return (f'a revolution tabulated ({self.intervals} intervals, about '
                    f'{self.memory_mb:.0f} MB, {self.build_s:.1f} s)')
        return (f'stepped in time ({self.substeps} steps per sample; a tabulated revolution '
                f'would need {self.intervals} intervals, about {self.memory_mb:.0f} MB and '
                f'{self.build_s:.1f} s)')


def highest_frequency_hz(dyn: GearDynamics) -> float:
    """Return the highest undamped natural frequency of the model (Hz)."""
    return dyn.natural_frequency_max() / TWO_PI


def _table_intervals(f_max: float, rpm: float, sample_rate: float, teeth: int,
                     steps_per_period: float) -> int:
    """Grid intervals of a tabulated revolution (as :class:`.propagation.PeriodicModel`)."""
    omega = rpm * TWO_PI / 60.0
    h_max = TWO_PI / (steps_per_period * TWO_PI * f_max) * omega     # rad per interval
    dphi = omega / sample_rate
    spr = TWO_PI / dphi
    if abs(spr - round(spr)) < 1e-9 * spr:
        base = int(round(spr)) * max(1, int(math.ceil(dphi / h_max)))
    else:
        base = max(8, int(math.ceil(TWO_PI / h_max)))
    return base + 3 * teeth


def _line_spectrum_terms(values: Mapping[str, Any], rpm: float, intervals: int,
                         teeth: int) -> float:
    """
    Bound the terms of the anti-alias filter's direct line-spectrum sum of a table build.

    As :meth:`.propagation.PeriodicModel._line_spectrum`: split intervals x Gauss points
    x (orders up to the cut-off + 1); the orders grow as 1 / speed, the Gauss points with
    the order times the interval.
    """
    cutoff = float(values.get('anti_alias_cutoff_hz', 0.0))
    if cutoff <= 0.0:
        return 0.0
    m_max = math.floor(cutoff / (rpm / 60.0))
    dphi = TWO_PI / max(intervals - 3 * teeth, 8)
    return (SPLIT_INTERVALS_PER_TOOTH * teeth * _gauss_points(m_max * dphi)
            * (m_max + 1.0))


def plan(values: Mapping[str, Any], n_channels: int, sample_rate: float,
         memory_mb: float, build_s: float, stepping: bool = False,
         dyn: GearDynamics | None = None, steps_per_period: float = 12.0,
         changed: set[str] | None = None) -> BuildPlan:
    """
    Choose the path of a model and estimate its cost (see the module docstring).

    ``stepping``: a speed profile runs (only the stepping path follows one).  ``dyn``: the
    model, if built already (its mesh stiffness gives the highest natural frequency).
    ``changed``: the parameters being changed, to name the culprit when nothing fits.
    Raises ParameterError when neither path fits.
    """
    if dyn is None:  # the analytical stiffness: an FE curve would take seconds to build
        dyn = GearDynamics(dict(values, stiffness_model='analytical'))
    check_deflection(dyn, changed)
    f_max = highest_frequency_hz(dyn)
    rpm = float(values['pinion_speed_rpm'])
    intervals = _table_intervals(f_max, rpm, sample_rate, dyn.pair.pinion.teeth,
                                 steps_per_period)
    line_terms = _line_spectrum_terms(values, rpm, intervals, dyn.pair.pinion.teeth)
    mem = (intervals * (BYTES_PER_INTERVAL + BYTES_PER_INTERVAL_CHANNEL * n_channels)
           + 32.0 * min(line_terms, LINE_CHUNK_TERMS)) / 1e6
    secs = BASE_SECONDS + intervals * SECONDS_PER_INTERVAL + line_terms * SECONDS_PER_LINE_TERM
    substeps = max(1, int(math.ceil(steps_per_period * f_max / sample_rate)))
    fits_table = not stepping and mem <= memory_mb and secs <= build_s
    if fits_table:
        return BuildPlan('table', f_max, intervals, mem, secs, substeps)
    if substeps <= MAX_SUBSTEPS:
        return BuildPlan('stepping', f_max, intervals, mem, secs, substeps)
    name, hint = _culprit(values, dyn, sample_rate, changed, steps_per_period)
    raise ParameterError(name, (
        f'the highest natural frequency of the model would be {f_max / 1e3:.4g} kHz: stepped '
        f'in time it needs {substeps} steps per sample (at most {MAX_SUBSTEPS} keep real '
        f'time at sample_rate_hz {sample_rate:g})'
        + ('' if stepping else f', and a tabulated revolution {mem:.0f} MB and {secs:.0f} s '
                               f'(build_memory_mb {memory_mb:g}, build_time_s {build_s:g})')
        + hint))


# the parameters that set the static mesh deflection, the likeliest culprit first
_DEFLECTION_PARAMS = ('load_torque_nm', 'youngs_modulus_pa', 'face_width_m', 'module_m',
                      'pinion_teeth', 'gear_teeth', 'pressure_angle_deg', 'addendum_coeff',
                      'dedendum_coeff', 'poisson_ratio', 'root_fillet_radius_coeff',
                      'pinion_bore_radius_m', 'gear_bore_radius_m',
                      'fillet_foundation_theta_f')


def static_deflection_m(dyn: GearDynamics) -> tuple[float, float]:
    """
    Return (largest quasi-static mesh deflection in m, lowest mesh stiffness in N/m).

    The gear's load over its base radius, ``load_torque_nm / rb2``, carried by the mesh
    stiffness (Eqs. 1-14) where it is lowest over a revolution (64 angles per mesh period;
    friction left out).
    """
    z = dyn.pair.pinion.teeth
    k = dyn.mesh_terms(np.arange(64 * z) * (TWO_PI / (64 * z)))[..., 0]
    k_min = float(np.min(k))
    return dyn.load / dyn.rb2 / k_min if k_min > 0 else math.inf, k_min


def check_deflection(dyn: GearDynamics, changed: set[str] | None = None) -> None:
    """
    Raise ParameterError when the teeth would deflect by more than the module under load.

    The potential energy method (Eqs. 1-14) is linear elasticity of a tooth whose shape
    does not change: a static mesh deflection of the tooth's own size (the module) would
    make the teeth pass through each other, and the dynamic model has no meaning there
    (such a model also defeats the stepping, whose mesh mode becomes hugely overdamped).
    Real gears deflect by well under a hundredth of the module at their rated load.
    """
    delta, k_min = static_deflection_m(dyn)
    module = float(dyn.values['module_m'])
    if delta <= MAX_DEFLECTION_MODULES * module:
        return
    blamed = [n for n in _DEFLECTION_PARAMS if changed and n in changed]
    name = blamed[0] if blamed else 'load_torque_nm'
    raise ParameterError(name, (
        f'under load_torque_nm {dyn.load:g} N m the teeth would deflect by {delta:.3g} m, '
        f'{delta / module:.3g} times module_m {module:g} (mesh stiffness {k_min:.3g} N/m '
        f'where it is lowest): the stiffness model holds for deflections far below the '
        f'module; lower the load or make the teeth stiffer (youngs_modulus_pa, '
        f'face_width_m, module_m)'))


# parameters that set the highest natural frequency, and the direction that lowers it
_LOWERS = {'pinion_mass_kg': 1, 'gear_mass_kg': 1, 'pinion_inertia_kgm2': 1,
           'gear_inertia_kgm2': 1, 'pinion_bearing_stiffness_n_per_m': -1,
           'gear_bearing_stiffness_n_per_m': -1, 'sample_rate_hz': 1}


def _culprit(values, dyn: GearDynamics, sample_rate: float, changed,
             steps_per_period: float) -> tuple[str, str]:
    """
    Return the parameter to blame and a hint of a value that fits.

    For a mass, inertia or bearing stiffness the value comes by bisection (the mesh
    stiffness does not depend on them).
    """
    from .params import SPECS
    candidates = [n for n in _LOWERS if changed is None or n in changed]
    if not candidates:
        names = sorted(changed or [])
        return (names[0] if names else 'pinion_mass_kg'), ''
    name = candidates[0]
    spec = SPECS[name]
    limit = MAX_SUBSTEPS * sample_rate / steps_per_period          # Hz
    if name == 'sample_rate_hz':
        need = steps_per_period * highest_frequency_hz(dyn) / MAX_SUBSTEPS
        return name, f'; the lowest sample_rate_hz that would do is {need:.6g}'
    phi = np.linspace(0.0, TWO_PI, 720, endpoint=False)
    k_mean = float(dyn.mesh_terms(phi)[:, 0].mean())

    def f_of(value: float) -> float:
        v = dict(values)
        v[name] = value
        return _f_max_quick(v, dyn, k_mean)

    lo, hi = float(spec.low), float(spec.high)
    good = hi if _LOWERS[name] > 0 else lo
    if f_of(good) > limit:
        return name, ''
    bad = float(values[name])
    for _ in range(60):                  # geometric bisection between bad and good
        mid = math.sqrt(bad * good)
        if f_of(mid) > limit:
            bad = mid
        else:
            good = mid
    return name, f'; the nearest {name} that would build is about {good:.3g}'


def _f_max_quick(values, dyn: GearDynamics, k_mean: float) -> float:
    """
    Return the highest natural frequency (Hz) for other masses, inertias or bearings.

    With the mean mesh stiffness of ``dyn``, as :meth:`GearDynamics.natural_frequency_max`.
    """
    import scipy.linalg
    mp, mg = values['pinion_mass_kg'], values['gear_mass_kg']
    jp, jg = values['pinion_inertia_kgm2'], values['gear_inertia_kgm2']
    kp, kg = values['pinion_bearing_stiffness_n_per_m'], values['gear_bearing_stiffness_n_per_m']
    ratio = dyn.ratio
    j_total = jp + jg * ratio ** 2
    k_drive = j_total * (TWO_PI * values['drive_bandwidth_hz']) ** 2
    kmat = np.diag([kp, kp, kg, kg, k_drive, 0.0]) + k_mean * np.outer(dyn.g, dyn.g)
    w2 = scipy.linalg.eigh(kmat, np.diag([mp, mp, mg, mg, jp, jg]), eigvals_only=True)
    return math.sqrt(max(float(w2.max()), 0.0)) / TWO_PI

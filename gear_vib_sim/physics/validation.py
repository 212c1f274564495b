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
Consistency checks across parameters, cheap enough for a set-parameters callback.

:func:`gear_vib_sim.physics.params.check_value` checks one value against its range; this module
checks a whole set: the gear pair can be built (no interference, bores inside the root
circles, ...), the crack fits the tooth, and the sample rate resolves the mesh harmonics
asked for.  It builds no stiffness curve (a few tens of microseconds).

Pure module: no ROS import.
"""
from __future__ import annotations

from typing import Any, Mapping

from .geometry import GearPair
from .params import ParameterError
from .stiffness import Crack

__all__ = ['check_consistency', 'check_channels', 'check_anti_alias', 'check_buildable',
           'check_profile', 'COST_PARAMS']


def check_consistency(values: Mapping[str, Any], changed: set[str] | None = None) -> GearPair:
    """
    Raise ParameterError naming a parameter if ``values`` cannot be simulated.

    ``changed``: names being changed (None: all of them, at start-up); where a rule involves
    several parameters it names the one changed (speed, harmonics, sample rate, face
    width), so the reason points at what the user just did, and says which others it
    involves.
    """
    def pick(*names: str) -> str:
        return next((n for n in names if changed is None or n in changed), names[0])

    pair = GearPair.from_params(values)
    crack = Crack.from_params({k: v for k, v in values.items() if k.startswith('crack')
                               or k == 'cracked_tooth'})
    try:
        crack.validate(pair)
    except ParameterError as err:
        if err.name == 'crack_length_m' and pick('crack_length_m', 'face_width_m') != err.name:
            raise ParameterError('face_width_m', (
                f'{values["face_width_m"] * 1e3:.4g} mm is shorter than the crack '
                f'(crack_length_m = {values["crack_length_m"] * 1e3:.4g} mm): shorten the '
                'crack first, or set both together')) from None
        if (err.name == 'crack_depth_end_m'
                and pick('crack_depth_end_m', 'crack_depth_m') == 'crack_depth_m'):
            raise ParameterError('crack_depth_m', (
                f'{values["crack_depth_m"] * 1e3:.4g} mm is shallower than crack_depth_end_m '
                f'({values["crack_depth_end_m"] * 1e3:.4g} mm; Eq. 20: the crack is deepest '
                'at the face where it started): lower crack_depth_end_m first, or set both '
                'together')) from None
        raise
    if values['cracked_tooth'] >= pair.pinion.teeth:
        raise ParameterError('cracked_tooth', f'must be below pinion_teeth '
                                              f'({pair.pinion.teeth})')
    harmonics = values.get('required_mesh_harmonics')
    if harmonics is not None:
        profile = values.get('speed_profile') or []
        rpm = max([values['pinion_speed_rpm']] + [float(r) for r in profile[1::2]])
        fm = pair.mesh_frequency_hz(rpm)
        nyquist = values['sample_rate_hz'] / 2
        if harmonics * fm >= nyquist:
            name = pick('sample_rate_hz', 'speed_profile', 'pinion_speed_rpm',
                        'required_mesh_harmonics', 'pinion_teeth')
            if name == 'speed_profile' and not profile:
                name = 'pinion_speed_rpm'
            raise ParameterError(name, (
                f'mesh harmonic {harmonics} at {harmonics * fm:.0f} Hz (at {rpm:g} rpm, '
                f'{pair.pinion.teeth} teeth) is not below the Nyquist frequency '
                f'{nyquist:.0f} Hz of sample_rate_hz (required_mesh_harmonics)'))
    check_anti_alias(values)
    check_profile(values, changed)
    return pair


def check_profile(values: Mapping[str, Any], changed: set[str] | None = None) -> list:
    """
    Return the points of the speed profile in ``values`` (checked), or [].

    Raises ParameterError('speed_profile', ...) for a malformed profile, and
    ParameterError('pinion_speed_rpm', ...) when the speed alone changes under a running
    profile (the profile sets the speed; set the speed together with the profile).
    """
    from .speed_profile import parse_profile
    flat = values.get('speed_profile') or []
    points = parse_profile(flat)
    if (flat and changed is not None and 'pinion_speed_rpm' in changed
            and 'speed_profile' not in changed):
        raise ParameterError('pinion_speed_rpm', 'a speed_profile is running; set it to [] '
                                                 '(or to a new profile) together with the speed')
    return points


# parameters that move the model's highest natural frequency (and so its cost)
_COST_PARAMS = frozenset({
    'pinion_teeth', 'gear_teeth', 'module_m', 'face_width_m', 'pressure_angle_deg',
    'addendum_coeff', 'dedendum_coeff', 'youngs_modulus_pa', 'poisson_ratio',
    'pinion_bore_radius_m', 'gear_bore_radius_m', 'root_fillet_radius_coeff',
    'fillet_foundation_theta_f', 'pinion_inertia_kgm2', 'gear_inertia_kgm2',
    'pinion_mass_kg', 'gear_mass_kg', 'pinion_bearing_stiffness_n_per_m',
    'gear_bearing_stiffness_n_per_m', 'drive_bandwidth_hz', 'sample_rate_hz',
    'build_memory_mb', 'build_time_s', 'pinion_speed_rpm', 'speed_profile', 'channels',
    'load_torque_nm'})
COST_PARAMS = _COST_PARAMS
"""The parameters :func:`check_buildable` depends on: two sets equal in these build alike."""


def check_buildable(values: Mapping[str, Any], changed: set[str] | None = None,
                    n_channels: int = 10) -> None:
    """
    Raise ParameterError unless the model of ``values`` can be built and run in time.

    :func:`.cost.plan` on the whole set, when one of the parameters that move its cost
    changed (None: always): a tabulated revolution within ``build_memory_mb`` and
    ``build_time_s``, or steps in time that keep up with the sample rate; and a static
    mesh deflection below the module (:func:`.cost.check_deflection`).  Costs a
    mesh-stiffness build (a few tenths of a second).
    """
    if changed is not None and not (set(changed) & _COST_PARAMS):
        return
    changed = None if changed is None else set(changed) & _COST_PARAMS
    from .cost import plan
    plan(values, n_channels, float(values['sample_rate_hz']),
         float(values.get('build_memory_mb', 512.0)), float(values.get('build_time_s', 4.0)),
         stepping=bool(values.get('speed_profile')), changed=changed)


def check_anti_alias(values: Mapping[str, Any]) -> None:
    """
    Check that the anti-alias cutoff is off or below the Nyquist frequency.

    Raise ParameterError('anti_alias_cutoff_hz', ...) unless the anti-alias cutoff is 0
    (off) or below the Nyquist frequency sample_rate_hz / 2.
    """
    cutoff = values.get('anti_alias_cutoff_hz', 0.0)
    nyquist = values['sample_rate_hz'] / 2
    if cutoff and cutoff >= nyquist:
        raise ParameterError(
            'anti_alias_cutoff_hz',
            f'{cutoff:g} Hz is not below the Nyquist frequency {nyquist:g} Hz of '
            f'sample_rate_hz; an anti-alias filter must cut below it (0 turns it off)')


def check_channels(channels, known) -> list[str]:
    """Return the channel list, each one known; raises ParameterError('channels', ...)."""
    if not channels:
        raise ParameterError('channels', 'name at least one channel (time_s and pinion_angle '
                                         'are published besides)')
    always = [c for c in channels if c in ('time_s', 'pinion_angle')]
    if always:
        raise ParameterError('channels', f'{", ".join(always)} are always published (the '
                                         'first two columns); leave them out of channels')
    unknown = [c for c in channels if c not in known]
    if unknown:
        raise ParameterError('channels', f'unknown channel(s) {", ".join(unknown)}; known: '
                                         f'{", ".join(known)}')
    if len(set(channels)) != len(channels):
        raise ParameterError('channels', 'a channel is listed twice')
    return list(channels)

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

__all__ = ['check_consistency', 'check_channels', 'check_anti_alias']


def check_consistency(values: Mapping[str, Any], changed: set[str] | None = None) -> GearPair:
    """
    Raise ParameterError naming a parameter if ``values`` cannot be simulated.

    ``changed``: names being changed; when the Nyquist rule fails it names the changed one
    (speed or harmonics) so the reason points at what the user just did.
    """
    pair = GearPair.from_params(values)
    Crack.from_params({k: v for k, v in values.items() if k.startswith('crack')
                       or k == 'cracked_tooth'}).validate(pair)
    if values['cracked_tooth'] >= pair.pinion.teeth:
        raise ParameterError('cracked_tooth', f'must be below pinion_teeth '
                                              f'({pair.pinion.teeth})')
    harmonics = values.get('required_mesh_harmonics')
    if harmonics is not None:
        fm = pair.mesh_frequency_hz(values['pinion_speed_rpm'])
        nyquist = values['sample_rate_hz'] / 2
        if harmonics * fm >= nyquist:
            names = [n for n in ('pinion_speed_rpm', 'required_mesh_harmonics', 'pinion_teeth')
                     if changed is None or n in changed]
            raise ParameterError(
                names[0] if names else 'pinion_speed_rpm',
                f'mesh harmonic {harmonics} at {harmonics * fm:.0f} Hz is not below the '
                f'Nyquist frequency {nyquist:.0f} Hz of sample_rate_hz')
    check_anti_alias(values)
    return pair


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
    unknown = [c for c in channels if c not in known]
    if unknown:
        raise ParameterError('channels', f'unknown channel(s) {", ".join(unknown)}; known: '
                                         f'{", ".join(known)}')
    if len(set(channels)) != len(channels):
        raise ParameterError('channels', 'a channel is listed twice')
    return list(channels)

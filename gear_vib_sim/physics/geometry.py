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
Involute spur gear geometry: tooth profile, path of contact, contact ratio.

Coordinates of one tooth (Chen & Shao 2011, Fig. 1; Tian 2004): ``y`` runs along the tooth
centre line from the gear centre, ``h`` is the half thickness (distance from the centre
line to the flank).  The flank is, from the root up:

1. an optional root fillet (circular arc of radius ``root_fillet_radius_coeff * module``,
   tangent to the root circle and to the straight flank);
2. a straight radial flank from the root circle up to the base circle, at the polar angle
   ``alpha2`` of the involute's start (only where the root circle lies below the base
   circle, as it does for both gears of the paper; docs/model.md);
3. the involute from the base circle (or the root circle, if that is larger) to the tip.

A point of the involute is given by its roll angle ``t`` (the tangent of the pressure angle
at that radius).  In the paper's angle form (Tian) the integration variable is
``alpha = alpha2 - t`` and the load angle at a contact point of roll angle ``t_c`` is
``alpha1 = t_c - alpha2``.

The path of contact is measured by ``s``, the distance along the line of action from the
pinion's tangent point T1; the gear's tangent point T2 is at ``s = L = C sin(phi)``.

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping

import numpy as np

from .params import ParameterError, resolve

__all__ = ['Gear', 'GearPair', 'involute']


def involute(angle: float) -> float:
    """inv(a) = tan(a) - a."""
    return math.tan(angle) - angle


@dataclass(frozen=True)
class Gear:
    """
    One external involute spur gear.

    Radii in metres, angles in radians.  ``prefix`` names the parameters (``pinion`` or
    ``gear``) in error messages.
    """

    teeth: int
    module: float
    pressure_angle: float
    addendum_coeff: float
    dedendum_coeff: float
    bore_radius: float
    fillet_radius_coeff: float
    prefix: str = 'pinion'

    @property
    def pitch_radius(self) -> float:
        return self.module * self.teeth / 2.0

    @property
    def base_radius(self) -> float:
        return self.pitch_radius * math.cos(self.pressure_angle)

    @property
    def tip_radius(self) -> float:
        return self.pitch_radius + self.addendum_coeff * self.module

    @property
    def root_radius(self) -> float:
        return self.pitch_radius - self.dedendum_coeff * self.module

    @property
    def alpha2(self) -> float:
        """Half tooth angle at the base circle: pi/(2Z) + inv(phi) (docs/model.md)."""
        return math.pi / (2 * self.teeth) + involute(self.pressure_angle)

    @property
    def fillet_radius(self) -> float:
        return self.fillet_radius_coeff * self.module

    @property
    def roll_tip(self) -> float:
        """Roll angle of the involute at the tip circle."""
        return math.sqrt((self.tip_radius / self.base_radius) ** 2 - 1.0)

    @property
    def roll_start(self) -> float:
        """
        Return the roll angle where the involute starts.

        0 at the base circle, more if the root circle lies above it.
        """
        r0 = max(self.root_radius, self.base_radius)
        return math.sqrt(max((r0 / self.base_radius) ** 2 - 1.0, 0.0))

    # -- flank ---------------------------------------------------------------------
    def involute_point(self, t):
        """
        (y, h) of the involute point of roll angle ``t`` (array or float).

        h = rb [t cos(alpha2 - t) + sin(alpha2 - t)], y = rb [cos(alpha2 - t) - t sin(alpha2 - t)]
        (the paper's h and x with alpha = alpha2 - t).
        """
        a = self.alpha2 - np.asarray(t, dtype=float)
        rb = self.base_radius
        t = np.asarray(t, dtype=float)
        return rb * (np.cos(a) - t * np.sin(a)), rb * (t * np.cos(a) + np.sin(a))

    @property
    def fillet_center_angle(self) -> float:
        """
        Polar angle (from the centre line) of the fillet centre; alpha2 without fillet.

        It is also the half angle theta_f of the tooth at the root circle (Sainsot, Eq. 11).
        """
        rho = self.fillet_radius
        if rho == 0.0:
            return self.alpha2
        return self.alpha2 + math.asin(rho / (self.root_radius + rho))

    @property
    def root_half_angle(self) -> float:
        """theta_f: half angle of the tooth at the root circle (Sainsot, Fig. 2)."""
        return self.fillet_center_angle if self.root_radius < self.base_radius else (
            self.alpha2 - involute(math.acos(self.base_radius / self.root_radius)))

    @property
    def y_root(self) -> float:
        """Centre-line coordinate where the tooth (the cantilever) starts."""
        return self.root_radius * math.cos(self.root_half_angle)

    @property
    def y_fillet_top(self) -> float:
        """Centre-line coordinate where the fillet meets the straight flank."""
        if self.fillet_radius == 0.0 or self.root_radius >= self.base_radius:
            return self.y_root
        rc = self.root_radius + self.fillet_radius
        return rc * math.cos(self.fillet_center_angle - self.alpha2) * math.cos(self.alpha2)

    @property
    def y_base(self) -> float:
        """Centre-line coordinate where the involute starts."""
        return float(self.involute_point(self.roll_start)[0])

    def flank_half_thickness(self, y):
        """Half thickness h(y) on the fillet and the straight flank (y below y_base)."""
        y = np.asarray(y, dtype=float)
        h_line = y * math.tan(self.alpha2)
        if self.fillet_radius == 0.0:
            return h_line
        rho = self.fillet_radius
        rc = self.root_radius + rho
        phi = self.fillet_center_angle
        hc, yc = rc * math.sin(phi), rc * math.cos(phi)
        h_arc = hc - np.sqrt(np.clip(rho ** 2 - (y - yc) ** 2, 0.0, None))
        return np.where(y < self.y_fillet_top, h_arc, h_line)

    def root_half_thickness(self, height: float = 0.0) -> float:
        """
        Return the half thickness of the tooth ``height`` above its root.

        Half thickness of the tooth ``height`` above its root along the centre line,
        on the fillet or straight flank (or at the involute start if the root circle lies
        above the base circle; then only height 0 is below the involute).
        """
        if self.root_radius >= self.base_radius:
            return float(self.involute_point(self.roll_start)[1])
        return float(self.flank_half_thickness(self.y_root + height))

    def validate(self) -> None:
        """Raise ParameterError if the gear cannot be modelled."""
        p = self.prefix
        if self.root_radius <= 0:
            raise ParameterError(f'{p}_teeth', 'root circle radius is not positive')
        if self.bore_radius >= self.root_radius:
            raise ParameterError(
                f'{p}_bore_radius_m',
                f'bore radius {self.bore_radius * 1e3:.3g} mm must be smaller than the root '
                f'circle radius {self.root_radius * 1e3:.4g} mm')
        tip_half_angle = self.alpha2 - involute(math.acos(self.base_radius / self.tip_radius))
        if tip_half_angle <= 0:
            raise ParameterError(f'{p}_teeth', 'pointed teeth: the tooth thickness at the tip '
                                               'circle is not positive (raise the tooth count '
                                               'or lower addendum_coeff)')
        if self.fillet_radius > 0:
            if self.root_radius >= self.base_radius:
                raise ParameterError('root_fillet_radius_coeff',
                                     'a root fillet is modelled only on the straight flank '
                                     f'below the base circle; the {p} root circle lies above '
                                     'its base circle')
            rc = self.root_radius + self.fillet_radius
            r_tangent = rc * math.cos(self.fillet_center_angle - self.alpha2)
            if r_tangent > self.base_radius:
                raise ParameterError('root_fillet_radius_coeff',
                                     f'the {p} root fillet would reach above the base circle '
                                     f'(fillet top at r = {r_tangent * 1e3:.4g} mm > '
                                     f'{self.base_radius * 1e3:.4g} mm)')


@dataclass(frozen=True)
class GearPair:
    """The pinion (driving) and gear (driven) of one mesh, with material and face width."""

    pinion: Gear
    gear: Gear
    face_width: float
    youngs_modulus: float
    poisson_ratio: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> 'GearPair':
        """Build from parameter values (defaults: Table 2), checking consistency."""
        v = resolve(values)
        common = {'module': v['module_m'], 'pressure_angle': math.radians(v['pressure_angle_deg']),
                  'addendum_coeff': v['addendum_coeff'], 'dedendum_coeff': v['dedendum_coeff'],
                  'fillet_radius_coeff': v['root_fillet_radius_coeff']}
        pair = cls(
            pinion=Gear(teeth=v['pinion_teeth'], bore_radius=v['pinion_bore_radius_m'],
                        prefix='pinion', **common),
            gear=Gear(teeth=v['gear_teeth'], bore_radius=v['gear_bore_radius_m'],
                      prefix='gear', **common),
            face_width=v['face_width_m'], youngs_modulus=v['youngs_modulus_pa'],
            poisson_ratio=v['poisson_ratio'])
        pair.validate()
        return pair

    # -- line of action --------------------------------------------------------------
    @property
    def center_distance(self) -> float:
        return self.pinion.pitch_radius + self.gear.pitch_radius

    @property
    def line_length(self) -> float:
        """L = T1 T2, the line of action between the tangent points: C sin(phi)."""
        return self.center_distance * math.sin(self.pinion.pressure_angle)

    @property
    def s_start(self) -> float:
        """Start of contact A: the gear's tip circle on the line of action."""
        g = self.gear
        return self.line_length - math.sqrt(g.tip_radius ** 2 - g.base_radius ** 2)

    @property
    def s_end(self) -> float:
        """End of contact E: the pinion's tip circle on the line of action."""
        p = self.pinion
        return math.sqrt(p.tip_radius ** 2 - p.base_radius ** 2)

    @property
    def s_pitch(self) -> float:
        """Pitch point P: rp sin(phi)."""
        return self.pinion.pitch_radius * math.sin(self.pinion.pressure_angle)

    @property
    def path_length(self) -> float:
        return self.s_end - self.s_start

    @property
    def base_pitch(self) -> float:
        return 2 * math.pi * self.pinion.base_radius / self.pinion.teeth

    @property
    def contact_ratio(self) -> float:
        """Length of the path of contact over the base pitch."""
        return self.path_length / self.base_pitch

    @property
    def mesh_period_angle(self) -> float:
        """Pinion rotation of one mesh period, 2 pi / Z1."""
        return 2 * math.pi / self.pinion.teeth

    @property
    def contact_angle(self) -> float:
        """Pinion rotation while one tooth pair is in contact: path length / rb1."""
        return self.path_length / self.pinion.base_radius

    def roll_angles(self, s):
        """Roll angles (pinion, gear) of the contact point at line position ``s``."""
        s = np.asarray(s, dtype=float)
        return s / self.pinion.base_radius, (self.line_length - s) / self.gear.base_radius

    def mesh_frequency_hz(self, pinion_speed_rpm: float) -> float:
        return self.pinion.teeth * pinion_speed_rpm / 60.0

    def validate(self) -> None:
        self.pinion.validate()
        self.gear.validate()
        if self.s_start < self.pinion.base_radius * self.pinion.roll_start:
            raise ParameterError(
                'gear_teeth', 'involute interference: the gear tip would meet the pinion below '
                'the start of its involute (raise pinion_teeth or lower addendum_coeff)')
        if self.line_length - self.s_end < self.gear.base_radius * self.gear.roll_start:
            raise ParameterError(
                'pinion_teeth', 'involute interference: the pinion tip would meet the gear '
                'below the start of its involute (raise gear_teeth or lower addendum_coeff)')
        if self.contact_ratio < 1.0:
            raise ParameterError('addendum_coeff',
                                 f'contact ratio {self.contact_ratio:.3f} is below 1: the '
                                 'gears would lose contact between teeth')
        if self.contact_ratio >= 2.0:
            raise ParameterError('addendum_coeff',
                                 f'contact ratio {self.contact_ratio:.3f} is 2 or more; the '
                                 'model handles one or two pairs in contact only')

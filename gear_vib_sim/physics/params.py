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
The public parameter contract: names, defaults, units, ranges (ROS and CLI alike).

Every parameter that the nodes declare and the ``gear-vib`` command accepts is listed once
here, in :data:`SPECS`.  The ROS nodes build their ``ParameterDescriptor`` from these specs
and the CLI parses ``-p name:=value`` against them, so the two cannot drift apart.
``config/gear_pair.yaml`` holds the same defaults as a ROS 2 parameter file (a test checks
that they agree).

Units are SI unless the name says otherwise (``_deg``, ``_rpm``, ``_hz``).  Defaults are the
paper's Table 2 (gear pair) and Table 4 (dynamics); see ``docs/model.md``.

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import yaml

__all__ = [
    'ParamSpec', 'ParameterError', 'SPECS', 'SIMULATOR_SPECS', 'ALL_SPECS', 'DEFAULT_CHANNELS',
    'defaults', 'resolve', 'parse_override',
    'parse_overrides', 'load_params_file', 'check_value',
]


class ParameterError(ValueError):
    """
    A parameter value that is out of range, of the wrong type or inconsistent.

    ``name`` is the offending parameter, ``reason`` a sentence a user can act on.
    """

    def __init__(self, name: str, reason: str):
        super().__init__(f'{name}: {reason}')
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class ParamSpec:
    """
    One public parameter.

    ``low``/``high`` are inclusive bounds (None: unbounded).  ``runtime`` says whether a
    running node accepts a change (read_only otherwise); ``why_fixed`` says why not.
    """

    name: str
    default: Any
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    runtime: bool = True
    why_fixed: str = ''
    group: str = 'gear'
    item: type | None = None          # the type of a list's items (default: its default's)

    @property
    def kind(self) -> type:
        """Return the Python type of the value (bool, int, float, str or list)."""
        return type(self.default)


def _s(name, default, unit, description, low=None, high=None, **kw) -> ParamSpec:
    return ParamSpec(name, default, unit, description, low, high, **kw)


_GEAR = [
    _s('pinion_teeth', 30, '1', 'Number of teeth of the driving pinion (Table 2: 30).', 6, 400),
    _s('gear_teeth', 25, '1', 'Number of teeth of the driven gear (Table 2: 25).', 6, 400),
    _s('module_m', 0.002, 'm', 'Module (Table 2: 2 mm).', 1e-4, 0.1),
    _s('face_width_m', 0.020, 'm', 'Face width W of both gears (Table 2: 20 mm).', 1e-4, 1.0),
    _s('pressure_angle_deg', 20.0, 'deg', 'Pressure angle (Table 2: 20 deg).', 10.0, 35.0),
    _s('addendum_coeff', 1.0, '1', 'Addendum as a multiple of the module (full depth: 1.0).',
       0.5, 1.5),
    _s('dedendum_coeff', 1.25, '1',
       'Dedendum as a multiple of the module (full depth: 1.25).', 0.8, 2.0),
    _s('youngs_modulus_pa', 2.0e11, 'Pa', "Young's modulus of both gears (Table 2).",
       1e9, 1e12),
    _s('poisson_ratio', 0.3, '1', "Poisson's ratio of both gears (Table 2).", 0.0, 0.49),
    _s('pinion_bore_radius_m', 0.0076, 'm',
       'Hub bore radius r_int of the pinion (fillet-foundation term, Eq. 12). Not in the '
       'paper; 7.6 mm as in independent reproductions.', 1e-4, 1.0),
    _s('gear_bore_radius_m', 0.0065, 'm',
       'Hub bore radius r_int of the gear (Eq. 12). Not in the paper; 6.5 mm as in '
       'independent reproductions.', 1e-4, 1.0),
    _s('root_fillet_radius_coeff', 0.0, '1',
       'Cutter tip (root fillet) radius as a multiple of the module. Not in the paper; 0 '
       'means the straight radial flank meets the root circle in a corner.', 0.0, 0.6),
]

_CRACK = [
    _s('crack_depth_m', 0.0, 'm',
       'Crack depth q0 at the face x = W where the crack starts (Eqs. 7, 19, 20).', 0.0, 0.05,
       group='crack'),
    _s('crack_depth_end_m', 0.0, 'm',
       'Crack depth q2 at the other face x = 0, once the crack runs through the width '
       '(Eq. 20); used only when crack_length_m equals the face width.', 0.0, 0.05,
       group='crack'),
    _s('crack_length_m', 0.0, 'm',
       'Crack length Wc along the face width, from the face x = W (Eq. 19); equal to '
       'face_width_m for a crack through the width.', 0.0, 1.0, group='crack'),
    _s('crack_angle_deg', 60.0, 'deg',
       'Crack inclination alpha_c to the tooth centre line (Eq. 7).', 10.0, 89.0,
       group='crack'),
    _s('crack_start_height_m', 0.0, 'm',
       'Where the crack mouth lies on the flank, as a height along the tooth centre line '
       'above the tooth root. Not in the paper (Chaari et al.: at the root circle, the '
       'default); it must stay below the involute.', 0.0, 0.05, group='crack'),
    _s('cracked_tooth', 0, '1', 'Index of the cracked pinion tooth (0 is the first tooth '
       'to enter the mesh after pinion angle 0).', 0, 399, group='crack'),
]

_RUN = [
    _s('pinion_speed_rpm', 2000.0, 'rpm', 'Nominal speed of the driving pinion (Table 2).',
       1.0, 20000.0, group='run'),
    _s('load_torque_nm', 60.0, 'N m', 'Load torque on the driven gear (paper: 60 N m).',
       0.0, 1e5, group='run'),
    _s('speed_profile', [], '[s, rpm, ...]', 'A nominal pinion speed that follows a profile '
       'from the moment it is set: (time, rpm) points flattened [t0, rpm0, t1, rpm1, ...], '
       'times in simulated seconds from then, strictly increasing; the speed is linear '
       'between points (from the speed in effect at time 0), then holds the last. [10, 3000] '
       'is a ramp to 3000 rpm over 10 s, [0, 10, 10, 3000] a step to 10 rpm and a run-up. '
       'Empty: the constant pinion_speed_rpm.', group='run', item=float),
]

_DYNAMICS = [
    _s('pinion_inertia_kgm2', 2.0e-4, 'kg m^2',
       'Polar moment of inertia of the pinion (Table 4, read as 2.0e-4: a solid steel disc '
       'of the pitch radius and 20 mm width, as the masses are; the extracted text prints '
       '2e-3).', 1e-9, 1e3,
       group='dynamics'),
    _s('gear_inertia_kgm2', 0.96e-4, 'kg m^2', 'Polar moment of inertia of the gear (Table 4).',
       1e-9, 1e3, group='dynamics'),
    _s('pinion_mass_kg', 0.4439, 'kg', 'Mass of the pinion (Table 4).', 1e-4, 1e4,
       group='dynamics'),
    _s('gear_mass_kg', 0.3083, 'kg', 'Mass of the gear (Table 4).', 1e-4, 1e4,
       group='dynamics'),
    _s('pinion_bearing_stiffness_n_per_m', 6.56e8, 'N/m',
       'Radial bearing stiffness of the pinion, x and y (Table 4).', 1e3, 1e12,
       group='dynamics'),
    _s('gear_bearing_stiffness_n_per_m', 6.56e8, 'N/m',
       'Radial bearing stiffness of the gear, x and y (Table 4).', 1e3, 1e12, group='dynamics'),
    _s('pinion_bearing_damping_ns_per_m', 1.8e3, 'N s/m',
       'Radial bearing damping of the pinion, x and y (Table 4).', 0.0, 1e7, group='dynamics'),
    _s('gear_bearing_damping_ns_per_m', 1.8e3, 'N s/m',
       'Radial bearing damping of the gear, x and y (Table 4).', 0.0, 1e7, group='dynamics'),
    _s('mesh_damping_ns_per_m', 67.0, 'N s/m', 'Mesh damping cm (Table 4).', 0.0, 1e6,
       group='dynamics'),
    _s('friction_coeff', 0.06, '1', 'Coulomb tooth friction coefficient mu (Table 4).',
       0.0, 0.5, group='dynamics'),
    _s('drive_bandwidth_hz', 5.0, 'Hz',
       'Bandwidth of the speed controller that makes the driving torque balance the load at '
       'the nominal speed (not in the paper; far below the mesh frequency).', 0.1, 100.0,
       group='dynamics'),
]

_OUTPUT = [
    _s('sample_rate_hz', 51200.0, 'Hz', 'Output sample rate (a common vibration DAQ rate).',
       1000.0, 1.0e6, runtime=False, group='output',
       why_fixed='consumers size their buffers and filters for one rate'),
    _s('noise_accel_mps2', 0.0, 'm/s^2',
       'Standard deviation of white measurement noise added to acceleration outputs.',
       0.0, 1e6, group='output'),
    _s('noise_disp_m', 0.0, 'm',
       'Standard deviation of white measurement noise added to displacement outputs.',
       0.0, 1.0, group='output'),
    _s('noise_seed', 0, '1', 'Seed of the measurement noise generator.', 0, 2**31 - 1,
       group='output'),
    _s('anti_alias_cutoff_hz', 20480.0, 'Hz',
       'Cutoff of the anti-alias filter applied in continuous time, before sampling, to the '
       'sensor outputs (channels ending in _disp, _vel, _accel): an ideal zero-phase '
       'brick-wall low-pass (shaft orders up to the cutoff pass unchanged, all above are '
       'removed), as a sigma-delta DAQ with its digital FIR does. Must be below '
       'sample_rate_hz / 2; 0 turns the filter off (point samples, with aliases). Default: '
       '0.4 x 51.2 kHz.', 0.0, 1.0e6, group='output'),
]

SPECS: dict[str, ParamSpec] = {
    s.name: s for s in (*_GEAR, *_CRACK, *_RUN, *_DYNAMICS, *_OUTPUT)
}
"""The model's parameters: what :func:`resolve` returns and the dynamics consume."""

DEFAULT_CHANNELS = ['pinion_x_accel', 'pinion_y_accel', 'gear_x_accel', 'gear_y_accel',
                    'pinion_x_disp', 'pinion_y_disp', 'gear_x_disp', 'gear_y_disp']

_SIMULATOR = [
    _s('publish_period_s', 0.02, 's', 'Simulated time covered by one vibration message.',
       0.001, 1.0, group='simulator'),
    _s('channels', list(DEFAULT_CHANNELS), '-',
       'Channels published on vibration besides time_s and pinion_angle (always there); '
       'names as in gear_vib_sim.physics.CHANNELS.', group='simulator'),
    _s('reliable', False, '-', 'Publish vibration with reliable QoS instead of sensor-data '
       '(best effort) QoS.', runtime=False, group='simulator',
       why_fixed="a publisher's QoS is fixed when it is created"),
    _s('real_time_factor', 1.0, '1', 'Simulated seconds per wall-clock second (1: paced '
       'to the wall clock; larger: faster, e.g. to record a data set).', 0.01, 1.0e4,
       group='simulator'),
    _s('produce_ahead_s', 0.1, 's', 'Wall-clock time by which messages are computed '
       'ahead of their publication (in a thread of their own), so that an expensive step '
       '(a model switch, a contact-loss revolution) delays no message; a change takes '
       'effect this much later.', 0.0, 2.0, group='simulator'),
    _s('fault_state_period_s', 1.0, 's', 'Wall-clock period of fault_state messages '
       '(also sent on every change).', 0.05, 3600.0, group='simulator'),
    _s('crack_growth_rate_mps', 0.0, 'm/s', 'Crack growth along the width: crack_length_m '
       'grows by this much per simulated second up to the face width (paper Fig. 4).',
       0.0, 1.0, group='simulator'),
    _s('crack_depth_growth_rate_mps', 0.0, 'm/s', 'Once the crack runs through the width, '
       'crack_depth_end_m (q2) grows by this much per simulated second up to crack_depth_m '
       '(Eq. 20).', 0.0, 1.0, group='simulator'),
    _s('crack_growth_step_s', 0.5, 's', 'Simulated time between two applications of the '
       'growing crack (each one recomputes the mesh stiffness).', 0.01, 3600.0,
       group='simulator'),
    _s('build_memory_mb', 512.0, 'MB', 'Memory a model build may take: a constant speed is '
       'tabulated over a revolution when its estimated build needs at most this much and at '
       'most build_time_s; otherwise (low speeds, stiff models) the model is stepped in time, '
       'which needs more CPU but no tables.', 16.0, 1.0e6, group='simulator'),
    _s('build_time_s', 4.0, 's', 'Time a model build may take (see build_memory_mb).', 0.1,
       3600.0, group='simulator'),
    _s('required_mesh_harmonics', 4, '1', 'Updates that would put this mesh harmonic at or '
       'above the Nyquist frequency (sample_rate_hz / 2) are rejected (the paper tracks '
       'the 4th).', 1, 50, group='simulator'),
]

SIMULATOR_SPECS: dict[str, ParamSpec] = {s.name: s for s in _SIMULATOR}

ALL_SPECS: dict[str, ParamSpec] = {**SPECS, **SIMULATOR_SPECS}
"""The model's parameters and the simulator's own (the monitor's are in
:mod:`gear_vib_sim.signal_processing.monitor_config`)."""


def defaults(names: Iterable[str] | None = None) -> dict[str, Any]:
    """Return the default values (of the model's parameters, or of those named) as a fresh dict."""
    keys = SPECS.keys() if names is None else names
    return {k: ALL_SPECS[k].default for k in keys}


def check_value(name: str, value: Any, specs: Mapping[str, ParamSpec] | None = None) -> Any:
    """
    Check one value against its spec and return it in the spec's type.

    ``specs``: the table the name belongs to (default :data:`ALL_SPECS`).  Integers are
    accepted for float parameters (``5`` for ``5.0``), as ROS does not, but a user typing
    ``-p load_torque_nm:=5`` expects it.  Raises :class:`ParameterError`.
    """
    table = ALL_SPECS if specs is None else specs
    if name not in table:
        raise ParameterError(name, 'no such parameter')
    spec = table[name]
    kind = spec.kind
    if kind is str:
        if not isinstance(value, str):
            raise ParameterError(name, f'must be a string, got {value!r}')
        return value
    if kind is list:
        if value is None:        # rcl reads an empty YAML list ([]) as an unset value
            return []
        item = spec.item or (type(spec.default[0]) if spec.default else str)
        accepted = (int, float) if item is float else (item,)
        ok = isinstance(value, (list, tuple)) and all(
            isinstance(v, accepted) and not isinstance(v, bool) for v in value)
        if not ok:
            what = {int: 'integers', float: 'numbers'}.get(item, 'strings')
            raise ParameterError(name, f'must be a list of {what}, got {value!r}')
        return [float(v) for v in value] if item is float else list(value)
    if kind is bool:
        if not isinstance(value, bool):
            raise ParameterError(name, f'must be true or false, got {value!r}')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            kind is int and not float(value).is_integer()):
        raise ParameterError(name, f'must be {"an integer" if kind is int else "a number"}, '
                                   f'got {value!r}')
    value = kind(value) if kind is int else float(value)
    if not math.isfinite(value):
        raise ParameterError(name, f'must be finite, got {value!r}')
    if spec.low is not None and value < spec.low:
        raise ParameterError(name, f'{value!r} is below the minimum {spec.low!r} {spec.unit}')
    if spec.high is not None and value > spec.high:
        raise ParameterError(name, f'{value!r} is above the maximum {spec.high!r} {spec.unit}')
    return value


def resolve(overrides: Mapping[str, Any] | None = None,
            base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """
    Defaults, then ``base``, then ``overrides``, each value checked by :func:`check_value`.

    Only range and type are checked here; consistency between parameters (a crack deeper
    than the tooth, a bore larger than the root circle) is checked where the model is built
    (:func:`gear_vib_sim.physics.geometry.GearPair.from_params` and the stiffness model).
    """
    values = defaults()
    for layer in (base or {}), (overrides or {}):
        for name, value in layer.items():
            values[name] = check_value(name, value)
    return values


def parse_override(text: str, specs: Mapping[str, ParamSpec] | None = None) -> tuple[str, Any]:
    """Parse one ``name:=value`` as ``ros2 run ... -p`` does (the value is YAML)."""
    if ':=' not in text:
        raise ParameterError(text, "expected 'name:=value'")
    name, raw = text.split(':=', 1)
    name = name.strip()
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as exc:
        raise ParameterError(name, f'cannot parse value {raw!r}: {exc}') from None
    table = ALL_SPECS if specs is None else specs
    if isinstance(value, str) and name in table and table[name].kind in (int, float):
        try:  # YAML 1.1 reads '1e-3' as a string; a user means the number
            value = float(value)
        except ValueError:
            pass
    return name, check_value(name, value, table)


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """Parse several ``name:=value`` strings into a dict (later ones win)."""
    return dict(parse_override(t) for t in items)


def load_params_file(path: str | Path, node_name: str | None = None,
                     specs: Mapping[str, ParamSpec] | None = None,
                     check: Callable[[str, Any], Any] | None = None) -> dict[str, Any]:
    """
    Read a ROS 2 parameter YAML file and return the parameters that apply to a node.

    The file has the ROS 2 layout ``{node: {ros__parameters: {...}}}``, nested maps
    standing for dotted names as rcl reads them (``alarms: {rms: {warn: 2}}`` is
    ``alarms.rms.warn``); entries for ``/**``, for ``node_name`` (with or without a
    leading slash or namespace), or for every node when ``node_name`` is None are merged in
    file order.  Unknown names raise :class:`ParameterError` so a typo does not pass
    silently.  ``specs``: the parameters the node declares (default :data:`ALL_SPECS`);
    others are skipped for a named node.  ``check(name, value)`` checks one value (default
    :func:`check_value` against ``specs``).
    """
    table = ALL_SPECS if specs is None else specs
    if check is None:
        def check(name: str, value: Any) -> Any:
            return check_value(name, value, table)
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream) or {}
    if not isinstance(data, dict):
        raise ParameterError(str(path), 'not a ROS 2 parameter file (top level must be a map)')
    merged: dict[str, Any] = {}
    for key, body in data.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ParameterError(str(path), f"entry {key!r} has no 'ros__parameters'")
        short = str(key).rstrip('/').split('/')[-1]
        if node_name is None or key in ('/**', '**') or short == node_name.split('/')[-1]:
            for name, value in _flatten(body['ros__parameters'] or {}):
                if name in table:
                    merged[name] = check(name, value)
                elif node_name is None:
                    raise ParameterError(name, f'unknown parameter in {path}')
    return merged


def _flatten(params: Mapping[str, Any], prefix: str = '') -> Iterable[tuple[str, Any]]:
    """(dotted name, value) of a ``ros__parameters`` map with nested maps."""
    for name, value in params.items():
        if isinstance(value, dict):
            yield from _flatten(value, f'{prefix}{name}.')
        else:
            yield f'{prefix}{name}', value

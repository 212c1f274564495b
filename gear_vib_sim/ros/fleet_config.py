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
A fleet description: many gearboxes, each a simulator and a monitor, in one YAML file.

    processes: 0                  # packed processes (0: one per core)
    defaults:                     # shared by every gearbox
      simulator: {noise_accel_mps2: 20.0, channels: [pinion_y_accel]}
      monitor: {channel: pinion_y_accel}
    gearboxes:
      - name: conveyor_1          # namespace /conveyor_1 unless 'namespace' is given
        simulator: {noise_seed: 1}
      - name: conveyor_2
        simulator: {noise_seed: 2, crack_depth_m: 1.0e-3, crack_length_m: 0.012}

The ``simulator`` and ``monitor`` sections hold the nodes' own parameters under the names
of their parameter files (``config/gear_pair.yaml``, ``config/simulator.yaml``,
``config/monitor.yaml``; nested maps are dotted names: ``alarms: {fm4: {warn: 2.0}}``).
A gearbox's section overrides the defaults name by name.  Every value is checked as the
node checks it at start-up (range and type, then the consistency of the set, and for the
simulator whether its model can be built and run in time), so a bad entry raises
:class:`FleetError` naming the gearbox and the parameter before anything starts.  The
monitor watches the gear pair of its simulator: ``pinion_teeth`` and ``gear_teeth`` come
from the simulator's section.

Pure module: no ROS import (the packed process is :mod:`.fleet`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import difflib
import os
from pathlib import Path
import re
from typing import Any, Iterable, Mapping

import yaml

from ..physics.equations import CHANNELS
from ..physics.params import _flatten, ALL_SPECS, check_value, ParameterError
from ..physics.validation import check_buildable, check_channels, check_consistency
from ..signal_processing.monitor_config import (check_param, MONITOR_PARAMS, MONITOR_TABLE,
                                                MonitorConfig)

__all__ = ['FleetError', 'Gearbox', 'Fleet', 'load_fleet', 'parse_fleet', 'part_of',
           'parse_part']

_TOP = ('processes', 'defaults', 'gearboxes')
_SECTIONS = ('simulator', 'monitor')
_GEARBOX_KEYS = ('name', 'namespace', *_SECTIONS)
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_NAMESPACE = re.compile(r'^(/[A-Za-z][A-Za-z0-9_]*)+$')
_TEETH = ('pinion_teeth', 'gear_teeth')
ALWAYS_COLUMNS = 2          # time_s and pinion_angle go with every vibration message


class FleetError(ParameterError):
    """
    A bad entry of a fleet description.

    ``gearbox`` names the gearbox ('' for the file's own keys), ``name`` the parameter or
    key and ``reason`` says what is wrong.
    """

    def __init__(self, gearbox: str, name: str, reason: str):
        super().__init__(name, reason)
        self.gearbox = gearbox
        self.args = (str(self),)

    def __str__(self) -> str:
        where = f'gearbox {self.gearbox}: ' if self.gearbox else ''
        return f'{where}{self.name}: {self.reason}'

    def __reduce__(self):
        """Pickle by gearbox, name and reason."""
        return (type(self), (self.gearbox, self.name, self.reason))


@dataclass(frozen=True)
class Gearbox:
    """
    One gearbox of a fleet: its namespace and the parameters of its two nodes.

    ``simulator`` and ``monitor`` hold the values that differ from the nodes' defaults,
    in the type each parameter is declared with (what the nodes get as overrides).
    """

    name: str
    namespace: str
    simulator: dict[str, Any] = field(default_factory=dict)
    monitor: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Fleet:
    """A validated fleet description: the gearboxes and the number of processes."""

    gearboxes: tuple[Gearbox, ...]
    processes: int = 0

    def process_count(self, cores: int | None = None) -> int:
        """
        Return the number of packed processes to run.

        ``processes`` if set, else one per core (``os.cpu_count()``), never more than
        there are gearboxes.
        """
        k = self.processes or cores or os.cpu_count() or 1
        return max(1, min(k, len(self.gearboxes)))

    def part(self, index: int, count: int) -> list[Gearbox]:
        """Return the gearboxes of process ``index`` of ``count`` (round robin)."""
        return part_of(self.gearboxes, index, count)


def part_of(items: Iterable[Any], index: int, count: int) -> list[Any]:
    """Return items ``index``, ``index + count``, ... (the share of one process)."""
    if count < 1 or not 0 <= index < count:
        raise ValueError(f'part {index}/{count}: need 0 <= index < count')
    return list(items)[index::count]


def parse_part(text: str) -> tuple[int, int]:
    """Parse ``I/K`` (process I of K, I from 0)."""
    try:
        index, count = (int(v) for v in text.split('/'))
        part_of([], index, count)
    except ValueError:
        raise ValueError(f'--part must be I/K with 0 <= I < K, got {text!r}') from None
    return index, count


def _section(gearbox: str, body: Any, what: str) -> dict[str, Any]:
    """Return a ``simulator``/``monitor`` section as {dotted name: value}."""
    if body is None:
        return {}
    if not isinstance(body, dict):
        raise FleetError(gearbox, what, f'must be a map of parameters, got {body!r}')
    return dict(_flatten(body))


def _unknown(gearbox: str, name: str, known: Iterable[str], node: str) -> FleetError:
    close = difflib.get_close_matches(name, sorted(known), n=3, cutoff=0.6)
    hint = f'; did you mean {", ".join(close)}?' if close else ''
    return FleetError(gearbox, name, f'the {node} has no such parameter{hint}')


def _check_simulator(gearbox: str, given: dict[str, Any], buildable: bool,
                     cache: dict) -> dict[str, Any]:
    """Check a simulator's parameters as the node does at start-up; return them typed."""
    out = {}
    for name, value in given.items():
        if name not in ALL_SPECS:
            raise _unknown(gearbox, name, ALL_SPECS, 'simulator')
        try:
            out[name] = check_value(name, value)
        except ParameterError as err:
            raise FleetError(gearbox, err.name, err.reason) from None
    values = {k: s.default for k, s in ALL_SPECS.items()}
    values.update(out)
    changed = {k for k, v in values.items() if v != ALL_SPECS[k].default}
    try:
        check_consistency(values, changed)
        channels = check_channels(values['channels'], CHANNELS)
        if buildable:  # a stiffness build each: the same model is checked once
            key = tuple(sorted((k, repr(v)) for k, v in values.items()
                               if not k.startswith(('noise', 'crack_growth', 'crack_depth_g'))))
            if key not in cache:
                check_buildable(values, changed or None, len(channels) + ALWAYS_COLUMNS)
                cache[key] = True
    except ParameterError as err:
        raise FleetError(gearbox, err.name, err.reason) from None
    return {k: v for k, v in out.items() if v != ALL_SPECS[k].default}


def _check_monitor(gearbox: str, given: dict[str, Any],
                   simulator: Mapping[str, Any]) -> dict[str, Any]:
    """Check a monitor's parameters as the node does; the teeth come from the simulator."""
    out = {}
    for name, value in given.items():
        if name in _TEETH:
            raise FleetError(gearbox, name, 'set it in the simulator section: the monitor '
                                            'takes the teeth of the gear pair it watches')
        if name not in MONITOR_PARAMS:
            raise _unknown(gearbox, name, MONITOR_PARAMS, 'monitor')
        if name == 'diagnostic_updater.use_fqn' and value is not True:
            raise FleetError(gearbox, name, 'must stay true in a fleet: without the '
                                            "namespace every gearbox's statuses on "
                                            '/diagnostics have the same names')
        try:
            out[name] = check_param(name, value)
        except ParameterError as err:
            raise FleetError(gearbox, err.name, err.reason) from None
    for name in _TEETH:
        if name in simulator:
            out[name] = simulator[name]
    try:
        config = MonitorConfig.from_params(out, set(out))
    except ParameterError as err:
        raise FleetError(gearbox, err.name, err.reason) from None
    channels = simulator.get('channels', ALL_SPECS['channels'].default)
    if config.channel not in channels:
        raise FleetError(gearbox, 'channel', f'{config.channel!r} is not published by its '
                                             f'simulator (channels: {", ".join(channels)})')
    return {k: v for k, v in out.items() if k in _TEETH or v != MONITOR_TABLE[k].default}


def parse_fleet(data: Any, buildable: bool = True) -> Fleet:
    """
    Check a fleet description (the YAML's content) and return it as a :class:`Fleet`.

    ``buildable``: also check that each simulator's model can be built and run in time
    (a mesh-stiffness build per distinct model, a few tenths of a second).  Raises
    :class:`FleetError` at the first bad entry.
    """
    if not isinstance(data, dict):
        raise FleetError('', 'gearboxes', 'a fleet description is a map with a gearboxes list')
    for key in data:
        if key not in _TOP:
            raise FleetError('', str(key), f'unknown key; a fleet description has '
                                           f'{", ".join(_TOP)}')
    processes = data.get('processes', 0)
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 0:
        raise FleetError('', 'processes', f'must be an integer >= 0 (0: one per core), '
                                          f'got {processes!r}')
    defaults = data.get('defaults') or {}
    if not isinstance(defaults, dict) or set(defaults) - set(_SECTIONS):
        raise FleetError('', 'defaults', f'must be a map with {" and/or ".join(_SECTIONS)}')
    shared = {s: _section('', defaults.get(s), f'defaults.{s}') for s in _SECTIONS}
    entries = data.get('gearboxes')
    if not isinstance(entries, list) or not entries:
        raise FleetError('', 'gearboxes', 'must be a non-empty list of gearboxes')
    gearboxes, names, spaces, cache = [], set(), set(), {}
    for i, entry in enumerate(entries):
        label = f'#{i + 1}'
        if not isinstance(entry, dict):
            raise FleetError(label, 'gearboxes', f'each gearbox is a map, got {entry!r}')
        name = entry.get('name')
        if not isinstance(name, str) or not _NAME.match(name):
            raise FleetError(label, 'name', f'must be a ROS name (a letter, then letters, '
                                            f'digits or _), got {name!r}')
        for key in entry:
            if key not in _GEARBOX_KEYS:
                raise FleetError(name, str(key), f'unknown key; a gearbox has '
                                                 f'{", ".join(_GEARBOX_KEYS)}')
        namespace = entry.get('namespace', '/' + name)
        if not isinstance(namespace, str) or not _NAMESPACE.match(namespace.rstrip('/') or
                                                                  '/'):
            raise FleetError(name, 'namespace', f'must be an absolute ROS namespace such as '
                                                f'/plant/{name}, got {namespace!r}')
        namespace = namespace.rstrip('/')
        if name in names:
            raise FleetError(name, 'name', 'given to two gearboxes')
        if namespace in spaces:
            raise FleetError(name, 'namespace', f'{namespace} is used by another gearbox')
        names.add(name)
        spaces.add(namespace)
        sim = {**shared['simulator'], **_section(name, entry.get('simulator'), 'simulator')}
        mon = {**shared['monitor'], **_section(name, entry.get('monitor'), 'monitor')}
        sim = _check_simulator(name, sim, buildable, cache)
        mon = _check_monitor(name, mon, sim)
        gearboxes.append(Gearbox(name, namespace, sim, mon))
    return Fleet(tuple(gearboxes), processes)


def load_fleet(path: str | Path, buildable: bool = True) -> Fleet:
    """Read and check a fleet description file (see :func:`parse_fleet`)."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise FleetError('', str(path), f'not YAML: {exc}') from None
    return parse_fleet(data, buildable)

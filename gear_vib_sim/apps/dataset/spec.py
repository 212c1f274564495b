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
The sweep spec of ``gear-vib dataset``: a YAML file turned into checked runs.

:func:`load_spec` reads a spec (layout in docs/datasets.md), expands its grid and its
seeded random draws into :class:`Run` objects and checks every run with the checks the
simulator node applies at start-up (:func:`~gear_vib_sim.physics.params.check_value`,
:func:`~gear_vib_sim.physics.validation.check_consistency`,
:func:`~gear_vib_sim.physics.validation.check_channels`,
:func:`~gear_vib_sim.physics.validation.check_buildable`), so a bad spec stops before any
run starts.  Errors are :class:`~gear_vib_sim.physics.params.ParameterError` naming the
parameter; the reason says where it was given and, for a run, which one.
"""
from __future__ import annotations

from dataclasses import dataclass
import difflib
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

from .labels import labels, SeverityClasses
from ..streaming import DTYPES
from ...physics.equations import CHANNELS
from ...physics.params import (ALL_SPECS, check_value, DEFAULT_CHANNELS, load_params_file,
                               ParameterError, SIMULATOR_SPECS, SPECS)
from ...physics.validation import (check_buildable, check_channels, check_consistency,
                                   COST_PARAMS)

__all__ = ['Spec', 'Run', 'load_spec', 'parse_spec', 'FORMATS', 'RUN_PARAMS', 'DURATION']

FORMATS = {'h5': '.h5', 'bag': '.bag', 'npz': '.npz'}
"""Output formats of a run and the suffix of their file (a bag is a directory)."""
DURATION = 'duration_s'
_SIM_RUN = ('publish_period_s', 'fault_state_period_s', 'required_mesh_harmonics')
RUN_PARAMS: tuple[str, ...] = (DURATION, *SPECS, *_SIM_RUN)
"""Every parameter a spec may set per run: the duration, the model's, and the simulator
node's that shape a recording (its live-only ones do not apply to a file)."""
_KEYS = ('name', 'seed', 'formats', 'dtype', 'channels', 'chunk_s', 'params_files', 'params',
         'grid', 'random', 'classes')
_DISTRIBUTIONS = ('uniform', 'loguniform', 'integers', 'choice')


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its number, file stem, where it comes from and its parameters."""

    index: int
    name: str                      # file stem, run_00017
    grid_index: int
    draw_index: int
    values: dict[str, Any]         # every name of RUN_PARAMS
    labels: dict[str, Any]         # cracked, crack_area_m2 (, severity)

    @property
    def model(self) -> dict[str, Any]:
        """Return what the simulator takes: the model's parameters and the message periods."""
        return {k: v for k, v in self.values.items() if k in SPECS or k in _SIM_RUN[:2]}


@dataclass(frozen=True)
class Spec:
    """A checked sweep: its options and every run."""

    name: str
    formats: tuple[str, ...]
    dtype: str
    channels: tuple[str, ...]
    chunk_s: float
    seed: int | None
    classes: SeverityClasses | None
    runs: tuple[Run, ...]
    text: str                       # the spec file as given

    def fingerprint(self) -> str:
        """Return a digest of what the files depend on (resuming needs the same one)."""
        body = {'formats': self.formats, 'dtype': self.dtype, 'channels': self.channels,
                'chunk_s': self.chunk_s, 'runs': [[r.name, r.values] for r in self.runs]}
        return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _hint(name: str) -> str:
    close = difflib.get_close_matches(name, RUN_PARAMS, n=3, cutoff=0.6)
    return f'; did you mean {", ".join(close)}?' if close else ''


def check_run_value(name: str, value: Any, where: str) -> Any:
    """Check one value of a run parameter; the error says where it was given."""
    if name == DURATION:
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value <= 0):
            raise ParameterError(name, f'{where}: must be a positive number of simulated '
                                       f'seconds, got {value!r}')
        return float(value)
    if name == 'channels':
        raise ParameterError(name, f'{where}: channels are the same for every run; set them '
                                   'at the top level of the spec')
    if name in ALL_SPECS and name not in RUN_PARAMS:
        raise ParameterError(name, f'{where}: a parameter of the live node only '
                                   f'({ALL_SPECS[name].description.split(".")[0]}); a '
                                   'recorded run does not use it')
    if name not in RUN_PARAMS:
        raise ParameterError(name, f'{where}: no such parameter{_hint(name)}')
    try:
        return check_value(name, value)
    except ParameterError as err:
        raise ParameterError(name, f'{where}: {err.reason}') from None


def _grid_values(key: str, raw: Any) -> list:
    """Return the values of one grid axis: a list, one value, linspace or range."""
    where = f'grid.{key}'
    if isinstance(raw, dict):
        if len(raw) != 1 or next(iter(raw)) not in ('linspace', 'range'):
            raise ParameterError(where, 'a map must be {linspace: [first, last, count]} or '
                                        '{range: [start, stop, step]}')
        (kind, args), = raw.items()
        if not (isinstance(args, list) and all(isinstance(a, (int, float))
                                               and not isinstance(a, bool) for a in args)):
            raise ParameterError(where, f'{kind} takes a list of numbers')
        if kind == 'linspace':
            if len(args) != 3 or int(args[2]) != args[2] or args[2] < 1:
                raise ParameterError(where, 'linspace takes [first, last, count >= 1]')
            n = int(args[2])
            return [args[0] + (args[1] - args[0]) * i / (n - 1) if n > 1 else args[0]
                    for i in range(n)]
        if not 2 <= len(args) <= 3 or not all(isinstance(a, int) for a in args):
            raise ParameterError(where, 'range takes integers [start, stop] or [start, stop, '
                                        'step], stop excluded')
        values = list(range(*args))
        if not values:
            raise ParameterError(where, f'range {args} is empty')
        return values
    values = raw if isinstance(raw, list) else [raw]
    if not values:
        raise ParameterError(where, 'an empty list gives no run')
    return values


def _grid(raw: Any) -> list[tuple[tuple[str, ...], list[tuple]]]:
    """Return the grid axes: (names, values) with a tuple of values per point."""
    if raw is None:
        return []
    if not isinstance(raw, dict):
        raise ParameterError('grid', 'must be a map of parameter: values')
    axes = []
    for key, spec in raw.items():
        names = tuple(n.strip() for n in str(key).split(','))
        points = []
        for value in _grid_values(str(key), spec):
            row = tuple(value) if len(names) > 1 and isinstance(value, list) else (value,)
            if len(row) != len(names):
                raise ParameterError(f'grid.{key}', f'each value must be a list of '
                                                    f'{len(names)} ({", ".join(names)})')
            points.append(tuple(check_run_value(n, v, f'grid.{key}')
                                for n, v in zip(names, row)))
        axes.append((names, points))
    return axes


def _distribution(name: str, raw: Any) -> Callable:
    """Return draw(rng) of one random parameter, its bounds checked as values."""
    where = f'random.params.{name}'
    if not isinstance(raw, dict) or len(raw) != 1 or next(iter(raw)) not in _DISTRIBUTIONS:
        raise ParameterError(where, 'must be {uniform: [low, high]}, {loguniform: [low, '
                                    'high]}, {integers: [low, high]} or {choice: [a, b, ...]}')
    (kind, args), = raw.items()
    if not isinstance(args, list) or not args:
        raise ParameterError(where, f'{kind} takes a non-empty list')
    checked = [check_run_value(name, a, f'{where}.{kind}') for a in args]
    if kind == 'choice':
        return lambda rng: checked[int(rng.integers(len(checked)))]
    if kind == 'integers':
        if (len(args) != 2 or not all(isinstance(a, int) and not isinstance(a, bool)
                                      for a in args) or args[0] > args[1]):
            raise ParameterError(where, 'integers takes integers [low, high], low <= high, '
                                        'both included')
        lo, hi = checked
        return lambda rng: int(rng.integers(lo, hi, endpoint=True))
    if len(args) != 2 or not checked[0] < checked[1]:
        raise ParameterError(where, f'{kind} takes [low, high] with low < high')
    lo, hi = checked
    if kind == 'loguniform':
        if lo <= 0:
            raise ParameterError(where, 'loguniform needs low > 0')
        return lambda rng: float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return lambda rng: float(rng.uniform(lo, hi))


def _random(raw: Any) -> tuple[int, dict[str, Callable]]:
    """Return (draws per grid point, {name: draw}) of the spec's ``random`` map."""
    if raw is None:
        return 1, {}
    if not isinstance(raw, dict) or set(raw) - {'draws', 'params'} or 'draws' not in raw:
        raise ParameterError('random', 'must be a map with draws (runs per grid point) and '
                                       'params ({name: distribution})')
    draws = raw['draws']
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ParameterError('random.draws', f'must be a positive integer, got {draws!r}')
    params = raw.get('params') or {}
    if not isinstance(params, dict):
        raise ParameterError('random.params', 'must be a map of parameter: distribution')
    return draws, {str(n): _distribution(str(n), d) for n, d in sorted(params.items())}


def _options(raw: Mapping[str, Any]) -> tuple:
    """Return (formats, dtype, channels, chunk_s, seed) checked."""
    formats = raw.get('formats', ['h5'])
    formats = [formats] if isinstance(formats, str) else formats
    if (not isinstance(formats, list) or not formats
            or any(f not in FORMATS for f in formats) or len(set(formats)) != len(formats)):
        raise ParameterError('formats', f'must list distinct formats among {", ".join(FORMATS)}'
                                        f', got {formats!r}')
    dtype = raw.get('dtype', 'float64')
    if dtype not in DTYPES:
        raise ParameterError('dtype', f'must be one of {", ".join(DTYPES)}, got {dtype!r}')
    channels = check_channels(raw.get('channels', list(DEFAULT_CHANNELS)), CHANNELS)
    chunk_s = raw.get('chunk_s', 1.0)
    if (isinstance(chunk_s, bool) or not isinstance(chunk_s, (int, float))
            or not math.isfinite(chunk_s) or chunk_s <= 0):
        raise ParameterError('chunk_s', f'must be a positive number of seconds, got {chunk_s!r}')
    seed = raw.get('seed')
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ParameterError('seed', f'must be a non-negative integer, got {seed!r}')
    return tuple(formats), dtype, tuple(channels), float(chunk_s), seed


def _base(raw: Mapping[str, Any], here: Path) -> dict[str, Any]:
    """Return the defaults, then each params file's values, then the spec's ``params``."""
    values: dict[str, Any] = {n: (SPECS.get(n) or SIMULATOR_SPECS[n]).default
                              for n in RUN_PARAMS if n != DURATION}
    files = raw.get('params_files') or []
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ParameterError('params_files', 'must be a list of ROS 2 parameter files')
    for name in files:
        path = (here / name) if not Path(name).is_absolute() else Path(name)
        try:
            loaded = load_params_file(path, 'simulator')
        except OSError as exc:
            raise ParameterError('params_files', f'{path}: {exc.strerror or exc}') from None
        values.update({k: v for k, v in loaded.items() if k in RUN_PARAMS})
    params = raw.get('params') or {}
    if not isinstance(params, dict):
        raise ParameterError('params', 'must be a map of parameter: value')
    for name, value in params.items():
        values[str(name)] = check_run_value(str(name), value, 'params')
    return values


def _describe(varied: Mapping[str, Any]) -> str:
    return ', '.join(f'{k}={v!r}' for k, v in varied.items())


def _check_run(run: Run, n_channels: int, varied: Mapping[str, Any], built: dict) -> None:
    """Check a run as the simulator node checks its start-up parameters."""
    where = f'run {run.index} ({run.name}{": " + _describe(varied) if varied else ""})'
    values = run.values
    try:
        model = {k: v for k, v in values.items() if k != DURATION}
        # as the node at start-up: a rule over several parameters blames one given
        given = {k for k, v in model.items() if v != ALL_SPECS[k].default} or None
        check_consistency(model, given)
        key = json.dumps([model.get(k) for k in sorted(COST_PARAMS)], default=str)
        if key not in built:
            check_buildable(model, given, n_channels)
            built[key] = True
    except ParameterError as err:
        raise ParameterError(err.name, f'{where}: {err.reason}') from None


def parse_spec(raw: Any, here: Path | str = '.', text: str = '') -> Spec:
    """
    Return the checked :class:`Spec` of a parsed YAML map (``here``: its directory).

    Raises :class:`~gear_vib_sim.physics.params.ParameterError` naming the parameter (or
    the spec key) of the first problem; nothing is written.
    """
    if not isinstance(raw, dict):
        raise ParameterError('spec', 'must be a YAML map (see docs/datasets.md)')
    unknown = [str(k) for k in raw if k not in _KEYS]
    if unknown:
        close = difflib.get_close_matches(unknown[0], _KEYS, n=2)
        raise ParameterError(unknown[0], f'not a key of a dataset spec (keys: '
                                         f'{", ".join(_KEYS)})'
                                         f'{"; did you mean " + close[0] + "?" if close else ""}')
    formats, dtype, channels, chunk_s, seed = _options(raw)
    base = _base(raw, Path(here))
    axes = _grid(raw.get('grid'))
    draws, dists = _random(raw.get('random'))
    if dists and seed is None:
        raise ParameterError('seed', 'random draws need a seed (an integer at the top level)')
    given = [n for names, _ in axes for n in names] + list(dists)
    twice = sorted({n for n in given if given.count(n) > 1}
                   | {n for n in given if n in (raw.get('params') or {})})
    if twice:
        raise ParameterError(twice[0], 'given in more than one of params, grid and random')
    if DURATION not in base and DURATION not in given:
        raise ParameterError(DURATION, 'the simulated seconds of each run: give it in params, '
                                       'grid or random')
    numeric = [n for n in RUN_PARAMS if n == DURATION or ALL_SPECS[n].kind in (int, float)]
    classes = (SeverityClasses.from_spec(raw['classes'], numeric + ['crack_area_m2'])
               if raw.get('classes') is not None else None)
    import numpy as np
    points = list(itertools.product(*[p for _, p in axes])) or [()]
    total = len(points) * draws
    width = max(5, len(str(total - 1)))
    runs, built = [], {}
    for gi, point in enumerate(points):
        fixed = {n: v for (names, _), row in zip(axes, point) for n, v in zip(names, row)}
        for di in range(draws):
            rng = np.random.default_rng([seed or 0, gi, di])
            drawn = {n: draw(rng) for n, draw in dists.items()}
            values = {**base, **fixed, **drawn}
            index = gi * draws + di
            run = Run(index, f'run_{index:0{width}d}', gi, di, values, {})
            _check_run(run, len(channels) + 2, {**fixed, **drawn}, built)
            runs.append(Run(index, run.name, gi, di, values, labels(values, classes)))
    return Spec(str(raw.get('name') or ''), formats, dtype, channels, chunk_s, seed, classes,
                tuple(runs), text)


def load_spec(path: str | Path) -> Spec:
    """Read and check a spec file; see :func:`parse_spec`."""
    p = Path(path)
    try:
        text = p.read_text(encoding='utf-8')
    except OSError as exc:
        raise ParameterError('SPEC', f'{p}: {exc.strerror or exc}') from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError('SPEC', f'{p} is not YAML: {exc}') from None
    return parse_spec(raw, p.parent, text)

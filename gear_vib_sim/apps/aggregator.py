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
A diagnostic_aggregator configuration that groups the monitors of several gearboxes.

The monitor publishes one status per check on ``/diagnostics``, named
``<fully qualified node name>: <check>`` (``/gearbox_1/monitor: fm4``).  The
configuration made here gives each gearbox one ``diagnostic_aggregator/GenericAnalyzer``:
it takes the statuses whose name starts with ``/<namespace>/monitor:``, shows them under
``/<path>/<namespace>/<check>`` (``remove_prefix`` drops the node name) and lists every
check the monitor publishes by default as ``expected``, so a missing one shows as
"Missing" until it arrives.  ``timeout`` marks an item stale when its status stops.

    gear-vib aggregator-config gearbox_1 gearbox_2 > my_aggregator.yaml
    ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file my_aggregator.yaml

``config/diagnostic_aggregator.yaml`` is this configuration for ``gearbox_1`` and
``gearbox_2``.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

import yaml

from ..signal_processing.monitor import Monitor
from ..signal_processing.monitor_config import indicator_names, MONITOR_SPECS

__all__ = ['aggregator_config', 'aggregator_yaml', 'monitor_checks']

ANALYZER = 'diagnostic_aggregator/GenericAnalyzer'
_RESERVED = ('path', 'pub_rate', 'other_as_errors', 'history_depth')


def monitor_checks(harmonics: Sequence[int] | None = None) -> list[str]:
    """Return the checks a monitor publishes: ``input``, then one per indicator."""
    if harmonics is None:
        harmonics = MONITOR_SPECS['harmonics'].default
    return [Monitor.INPUT, *indicator_names(harmonics)]


def aggregator_config(namespaces: Iterable[str], path: str = 'Gearboxes',
                      timeout_s: float = 5.0, node_name: str = 'monitor',
                      harmonics: Sequence[int] | None = None) -> dict[str, Any]:
    """
    Return the ROS parameters of diagnostic_aggregator's ``aggregator_node``.

    ROS parameters of diagnostic_aggregator's ``aggregator_node`` (its node name is
    ``analyzers``): one GenericAnalyzer per gearbox namespace, under ``/<path>``.
    """
    checks = monitor_checks(harmonics)
    params: dict[str, Any] = {'path': path, 'pub_rate': 1.0}
    seen = set()
    for ns in namespaces:
        ns = '/' + ns.strip('/')
        key = ns.strip('/').replace('/', '_')
        if not key or key in seen or key in _RESERVED:
            raise ValueError(f'namespace {ns!r} is empty, given twice or one of the '
                             f'aggregator\'s own parameters ({", ".join(_RESERVED)})')
        seen.add(key)
        prefix = f'{ns}/{node_name}'
        params[key] = {
            'type': ANALYZER,
            'path': key,
            'startswith': [f'{prefix}:'],
            'remove_prefix': [prefix],
            'expected': [f'{prefix}: {c}' for c in checks],
            'timeout': float(timeout_s),
        }
    return {'analyzers': {'ros__parameters': params}}


def aggregator_yaml(namespaces: Iterable[str], **kwargs: Any) -> str:
    """:func:`aggregator_config` as the text of a ROS 2 parameter file."""
    names = list(namespaces)
    head = ('# diagnostic_aggregator: one group per gearbox monitor '
            f'({", ".join(n.strip("/") for n in names)}).\n'
            '#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file '
            'THIS_FILE\n'
            '# Made by: gear-vib aggregator-config ' + ' '.join(n.strip('/') for n in names)
            + '\n')
    return head + yaml.safe_dump(aggregator_config(names, **kwargs), sort_keys=False,
                                 width=99)

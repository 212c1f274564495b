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
diagnostic_aggregator's naming rules, re-stated in Python for the tests.

diagnostic_aggregator is not installable here; these functions restate what its Jazzy
sources do with a status (GenericAnalyzer: match by startswith / contains / regex, items
kept by status name, output names under the analyzer's path with remove_prefix applied;
StatusItem: '/' in a name becomes ' '; the base path from the top-level 'path'), so a test
can apply them to the statuses the monitor really publishes.  Only what the shipped
configuration uses is restated.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import re

STALE = 3


def output_name(name: str) -> str:
    """Return StatusItem's output name: every '/' becomes ' '."""
    return name.replace('/', ' ')


def remove_leading_name_chaff(name: str, chaff: str) -> str:
    """removeLeadingNameChaff: drop chaff after the last '/', then a ':' and spaces."""
    if not chaff:
        return name
    last = name.rfind('/')
    start = name[:last] + '/'
    if name.find(chaff) == last + 1:
        name = name[:last + 1] + name[last + 1 + len(chaff):]
    if name.find(':', last) == last + 1:
        name = start + name[last + 2:]
    while name.find(' ', last) == last + 1:
        name = start + name[last + 2:]
    return name


@dataclass
class Item:
    name: str
    level: int
    message: str
    hardware_id: str = ''
    updated: float = 0.0


@dataclass
class GenericAnalyzer:
    path: str                        # the analyzer's own path, e.g. '/Gearboxes/gearbox_1'
    startswith: list[str] = field(default_factory=list)
    contains: list[str] = field(default_factory=list)
    regex: list[str] = field(default_factory=list)
    chaff: list[str] = field(default_factory=list)
    timeout: float = -1.0
    items: dict[str, Item] = field(default_factory=dict)

    @classmethod
    def from_params(cls, base_path: str, params: dict) -> GenericAnalyzer:
        prefixes = params.get('find_and_remove_prefix', [])
        a = cls(path=f'{base_path}/{params["path"]}',
                startswith=list(params.get('startswith', prefixes)),
                contains=list(params.get('contains', [])),
                regex=list(params.get('regex', [])),
                chaff=[output_name(c) for c in params.get('remove_prefix', prefixes)],
                timeout=float(params.get('timeout', 5.0)))
        if not (a.startswith or a.contains or a.regex):
            raise ValueError(f'{a.path}: not initialized with any way of checking '
                             'diagnostics (the aggregator refuses it)')
        for exp in params.get('expected', []):      # pre-added, stale until they arrive
            a.items[exp] = Item(exp, STALE, 'Missing')
        return a

    def match(self, name: str) -> bool:
        return (any(re.fullmatch(r, name) for r in self.regex)
                or any(name.startswith(s) for s in self.startswith)
                or any(c in name for c in self.contains))

    def analyze(self, item: Item) -> None:
        self.items[item.name] = item

    def report(self, now: float) -> list[Item]:
        out = []
        header = Item(self.path, 0, 'OK')
        all_stale = True
        for name, item in self.items.items():
            stale = self.timeout > 0 and now - item.updated > self.timeout
            level = STALE if stale else item.level
            header.level = max(header.level, level)
            all_stale = all_stale and level == STALE
            shown = f'{self.path}/{output_name(item.name)}'
            for c in self.chaff:
                shown = remove_leading_name_chaff(shown, c)
            out.append(Item(shown, level, item.message, item.hardware_id, item.updated))
        if not all_stale and header.level == STALE:
            header.level = 2
        return [header, *out]


class Aggregator:
    """The aggregator node with GenericAnalyzers from its ros__parameters, plus 'Other'."""

    def __init__(self, params: dict) -> None:
        base = '/' + params['path'] if params.get('path') else ''
        self.base = base
        self.analyzers = [GenericAnalyzer.from_params(base, body)
                          for key, body in params.items()
                          if isinstance(body, dict) and body.get('type', '').endswith(
                              'GenericAnalyzer')]
        self.other: dict[str, Item] = {}

    def feed(self, statuses: list[Item]) -> None:
        for st in statuses:
            matched = [a for a in self.analyzers if a.match(st.name)]
            for a in matched:
                a.analyze(st)
            if not matched:
                self.other[st.name] = st

    def report(self, now: float) -> dict[str, list[Item]]:
        return {a.path: a.report(now) for a in self.analyzers}

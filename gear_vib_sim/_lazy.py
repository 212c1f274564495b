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
Lazy re-exports for the subpackages' ``__init__`` (PEP 562).

A subpackage lists its public names and the module that defines each; a name is imported
on first use, so ``import gear_vib_sim.ros`` costs nothing until a node is asked for, and
``from gear_vib_sim.physics import Simulator`` works as a plain re-export would.
"""
from __future__ import annotations

import importlib
from typing import Callable, Mapping

__all__ = ['lazy_exports']


def lazy_exports(package: str, exports: Mapping[str, str],
                 namespace: dict) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """
    Return ``__getattr__`` and ``__dir__`` that import a package's names on first use.

    ``__getattr__`` and ``__dir__`` for ``package`` whose ``exports`` map each public
    name to the submodule that defines it; ``namespace`` is the package's ``globals()``
    (an imported name is cached there).
    """
    def __getattr__(name: str) -> object:
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f'module {package!r} has no attribute {name!r}') from None
        value = getattr(importlib.import_module(f'{package}.{module}'), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__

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
The mesh stiffness from tabulated finite-element pair curves (``stiffness_model``).

:class:`FeTabulatedStiffness` is a :class:`~.stiffness.MeshStiffness` whose pair curve
(Eq. 14, Eq. 17 for the cracked pinion tooth) is the FE pair stiffness of
:func:`~.fem.pair_stiffness_fe` (both bodies by FE, Hertz of Eq. 10 in series) at
``n_table`` Chebyshev-Lobatto points of the path of contact, interpolated by a cubic
spline.  Everything built on a pair curve (the two pair slots, the mesh over a
revolution, the dynamics of Eqs. 21-22) then follows the FE.  The tables are built once
per (pair, crack, FE settings) and kept for the process (:func:`fe_pair_table`).

Pure module: no ROS import.  Needs the ``fem`` extra.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Mapping

import numpy as np
from scipy.interpolate import CubicSpline

from . import fem
from .geometry import GearPair
from .params import ParameterError, resolve
from .stiffness import Crack, MeshStiffness

__all__ = ['FeTabulatedStiffness', 'fe_pair_table', 'mesh_model', 'STIFFNESS_MODELS']

STIFFNESS_MODELS = ('analytical', 'fem_calibrated')


def _nodes(pair: GearPair, n: int) -> np.ndarray:
    """Chebyshev-Lobatto points of the path of contact (ends included)."""
    u = (1 - np.cos(np.pi * np.arange(n) / (n - 1))) / 2
    return pair.s_start + pair.path_length * u


@lru_cache(maxsize=32)
def fe_pair_table(pair: GearPair, crack: Crack | None, settings: fem.FeSettings,
                  n_table: int) -> tuple[np.ndarray, np.ndarray]:
    """
    FE pair stiffness (N/m) at ``n_table`` points of the path: (s, k), cached.

    ``crack`` None: the healthy pair.  Arguments are frozen dataclasses, so equal models
    share one table.
    """
    s = _nodes(pair, n_table)
    k, _, _ = fem.pair_stiffness_fe(pair, s, crack, settings)
    return s, k


@dataclass
class FeTabulatedStiffness(MeshStiffness):
    """
    Mesh stiffness with FE pair curves (``stiffness_model: fem_calibrated``).

    ``n_table`` FE positions per pair curve (the spline's relative interpolation error is
    below 2e-4 at 17, ``test/test_fem.py``), ``fe_settings`` the FE model.
    """

    n_table: int = 17
    fe_settings: fem.FeSettings = field(default_factory=fem.FeSettings)

    def _spline(self, cracked: bool) -> CubicSpline:
        key = '_spline_cracked' if cracked else '_spline_healthy'
        if key not in self.__dict__:
            crack = self.crack if cracked and not self.crack.is_healthy else None
            s, k = fe_pair_table(self.pair, crack, self.fe_settings, self.n_table)
            self.__dict__[key] = CubicSpline(s, k)
        return self.__dict__[key]

    def pair_stiffness(self, s, cracked: bool = False):
        """Return the FE pair stiffness (N/m) at line positions ``s`` (spline of the table)."""
        s = np.asarray(s, dtype=float)
        pr = self.pair
        return self._spline(cracked)(np.clip(s, pr.s_start, pr.s_end))


def mesh_model(values: Mapping[str, Any] | None = None,
               stiffness_model: str = 'analytical') -> MeshStiffness:
    """
    Build the mesh stiffness model that ``stiffness_model`` names.

    'analytical': the potential-energy model (:class:`~.stiffness.MeshStiffness`);
    'fem_calibrated': :class:`FeTabulatedStiffness` (seconds to build the first time).
    """
    v = resolve(values)
    pair, crack = GearPair.from_params(v), Crack.from_params(v)
    if stiffness_model == 'analytical':
        return MeshStiffness(pair, crack)
    if stiffness_model == 'fem_calibrated':
        try:
            import skfem  # noqa: F401
            import triangle  # noqa: F401
        except ImportError as exc:
            raise ParameterError('stiffness_model', "'fem_calibrated' needs the 'fem' extra "
                                                    f'(scikit-fem, triangle): {exc}') from None
        return FeTabulatedStiffness(pair, crack)
    raise ParameterError('stiffness_model', f'must be one of {", ".join(STIFFNESS_MODELS)}, '
                                            f'not {stiffness_model!r}')

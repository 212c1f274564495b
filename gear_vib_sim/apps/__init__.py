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
Applications on top of the core and the ROS layer.

``gear-vib`` (:mod:`.cli`): ``main``; the live demo (:mod:`.demo`): ``Demo``; recordings
(:mod:`.recording`): ``Recording``, ``save_recording``, ``load_recording``; the indicator
report of a recording (:mod:`.report`): ``indicator_report``; the paper's figures
(:mod:`.figures`, needs matplotlib): ``make_figures``.  Labelled data sets, sweeps on
dask.distributed: the subpackage :mod:`.dataset` (``gear-vib dataset``).

Importing this package sets one BLAS thread for the process (before numpy loads), as
:mod:`gear_vib_sim.ros` does: the model build exponentiates thousands of 13 x 13
matrices one by one, and OpenBLAS's threads, woken and idling for each, make it several
times slower than one thread (docs/recording.md).
"""
import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

from .._lazy import lazy_exports  # noqa: E402 - after the BLAS setting, on purpose

_EXPORTS = {
    'main': 'cli',
    'Demo': 'demo',
    **dict.fromkeys(['Recording', 'save_recording', 'load_recording'], 'recording'),
    'indicator_report': 'report',
    'make_figures': 'figures',
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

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
Labelled data sets: ``gear-vib dataset SPEC.yaml --out DIR`` (docs/datasets.md).

The spec (:mod:`.spec`): ``load_spec``, ``parse_spec``, ``Spec``, ``Run``,
``RUN_PARAMS``, ``FORMATS``; the labels (:mod:`.labels`): ``labels``, ``crack_area_m2``,
``is_cracked``, ``SeverityClasses``; one run as a worker executes it (:mod:`.run`):
``execute``, ``output_paths``, ``is_complete``; the sweep on dask.distributed
(:mod:`.sweep`): ``run_sweep``, ``SweepResult``; the manifest (:mod:`.manifest`):
``write_manifest``, ``manifest_schema``, ``MANIFEST``.
"""
from ..._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(['load_spec', 'parse_spec', 'Spec', 'Run', 'RUN_PARAMS', 'FORMATS'],
                    'spec'),
    **dict.fromkeys(['labels', 'crack_area_m2', 'is_cracked', 'SeverityClasses'], 'labels'),
    **dict.fromkeys(['execute', 'output_paths', 'is_complete'], 'run'),
    **dict.fromkeys(['run_sweep', 'SweepResult'], 'sweep'),
    **dict.fromkeys(['write_manifest', 'manifest_schema', 'MANIFEST'], 'manifest'),
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

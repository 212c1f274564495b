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
The manifest of a data set: one Parquet row per run (pyarrow).

Parquet rather than CSV: typed columns (booleans, integers, exact float64, the speed
profile as a list), nulls for what a failed run lacks, and the spec itself in the file's
metadata; pandas (``pd.read_parquet``), polars, dask and pyarrow read it as it is.

Columns, in order: ``run``, ``name``, ``status`` ('ok' or 'failed'), ``reason`` (why a
run failed, '' otherwise), ``resumed`` (its files were complete before this sweep
started, so it was not run again), ``file_<format>`` (paths relative to the data set's
directory), ``samples``, ``elapsed_s`` and ``cpu_s`` (wall and CPU seconds of the run),
``worker`` (host:pid), the labels (``cracked``,
``crack_area_m2``, ``severity`` if the spec has classes), ``grid_index``, ``draw_index``,
then every run parameter (:data:`.spec.RUN_PARAMS`).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from .spec import DURATION, RUN_PARAMS, Spec
from ...physics.params import ALL_SPECS

__all__ = ['MANIFEST', 'write_manifest', 'manifest_schema']

MANIFEST = 'manifest.parquet'


def _param_type(name: str):
    import pyarrow as pa
    if name == DURATION:
        return pa.float64()
    kind = ALL_SPECS[name].kind
    return {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string(),
            list: pa.list_(pa.float64())}[kind]


def manifest_schema(spec: Spec):
    """Return the pyarrow schema of a spec's manifest, with the spec in its metadata."""
    import pyarrow as pa
    fields = [('run', pa.int64()), ('name', pa.string()), ('status', pa.string()),
              ('reason', pa.string()), ('resumed', pa.bool_())]
    fields += [(f'file_{f}', pa.string()) for f in spec.formats]
    fields += [('samples', pa.int64()), ('elapsed_s', pa.float64()), ('cpu_s', pa.float64()),
               ('worker', pa.string()),
               ('cracked', pa.bool_()), ('crack_area_m2', pa.float64())]
    if spec.classes is not None:
        fields.append(('severity', pa.string()))
    fields += [('grid_index', pa.int64()), ('draw_index', pa.int64())]
    fields += [(n, _param_type(n)) for n in RUN_PARAMS]
    meta = {'gear_vib_sim.spec': spec.text, 'gear_vib_sim.fingerprint': spec.fingerprint(),
            'gear_vib_sim.options': json.dumps({
                'name': spec.name, 'formats': spec.formats, 'dtype': spec.dtype,
                'channels': spec.channels, 'chunk_s': spec.chunk_s, 'seed': spec.seed,
                'classes': None if spec.classes is None else {
                    'by': spec.classes.by, 'edges': spec.classes.edges,
                    'names': spec.classes.names}})}
    return pa.schema(fields, metadata=meta)


def write_manifest(path: str | Path, spec: Spec, outcomes: Mapping[int, Mapping[str, Any]],
                   files: Mapping[int, Mapping[str, str]]) -> Path:
    """
    Write the manifest of ``spec`` to ``path`` (a temporary file, then renamed).

    ``outcomes[i]``: the run's :func:`.run.execute` result plus ``resumed``; ``files[i]``:
    {format: relative path} of run i.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq
    rows: list[dict[str, Any]] = []
    for run in spec.runs:
        o = outcomes[run.index]
        row = {'run': run.index, 'name': run.name, 'status': o['status'],
               'reason': o.get('reason', ''), 'resumed': bool(o.get('resumed', False)),
               **{f'file_{f}': p for f, p in files[run.index].items()},
               'samples': o.get('samples'), 'elapsed_s': o.get('elapsed_s'),
               'cpu_s': o.get('cpu_s'), 'worker': o.get('worker'), **run.labels,
               'grid_index': run.grid_index, 'draw_index': run.draw_index, **run.values}
        rows.append(row)
    table = pa.Table.from_pylist(rows, schema=manifest_schema(spec))
    path = Path(path)
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def read_rows(path: str | Path) -> Sequence[dict[str, Any]]:
    """Return the manifest's rows as dicts (pyarrow)."""
    import pyarrow.parquet as pq
    return pq.read_table(path).to_pylist()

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
``gear-vib bag-reindex DIR``: a complete bag again from one cut off by a crash.

A bag whose writer died (kill -9, power cut) has an ``.mcap`` file with every MCAP
chunk that reached the disk but no summary, no footer and no ``metadata.yaml``: rosbags
and ``ros2 bag play`` refuse it.  This reads the file as a stream (``mcap``'s
``StreamReader``) up to the last whole record, copies every message of the whole chunks
into a new MCAP file with the same topics, types, message definitions and offered QoS
(rosbags), writes ``metadata.yaml`` and puts both in place of the damaged file (written
beside it first, then renamed: a crash here leaves the damaged file as it was).  The
messages of the chunk being written when the writer died are lost; so is a bag whose
first chunk (which holds the topic definitions) never reached the disk.
"""
from __future__ import annotations

import os
from pathlib import Path
import shutil
from typing import Any

__all__ = ['reindex', 'run']


def _records(path: Path):
    """Yield the MCAP records of ``path`` up to the first one cut off or damaged."""
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader
    with path.open('rb') as stream:
        reader = StreamReader(stream, skip_magic=False, emit_chunks=False,
                              validate_crcs=True)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError, OSError):
            return


def reindex(bag: str | Path) -> dict[str, int]:
    """
    Rebuild the bag directory ``bag`` from its ``.mcap`` file; return counts per topic.

    Raises ``ValueError`` when ``bag`` holds no single ``.mcap`` file or nothing of it is
    readable.
    """
    from mcap.records import Channel, Message, Schema
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import get_typestore, Stores

    from .bag import open_bag

    bag = Path(bag)
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        raise ValueError(f'{bag}: expected one .mcap file, found {len(files)}')
    src = files[0]
    store = get_typestore(Stores.ROS2_JAZZY)
    work = bag / '.reindex'
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    out_dir = work / src.stem
    writer = open_bag(out_dir)
    schemas: dict[int, Any] = {}
    conns: dict[int, Any] = {}
    counts: dict[str, int] = {}
    try:
        for rec in _records(src):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel) and rec.schema_id in schemas:
                msgtype = schemas[rec.schema_id].name
                qos = parse_qos(rec.metadata.get('offered_qos_profiles', ''))
                if msgtype in store.types:
                    conn = writer.add_connection(rec.topic, msgtype, typestore=store,
                                                 offered_qos_profiles=qos)
                else:
                    conn = writer.add_connection(
                        rec.topic, msgtype, msgdef=schemas[rec.schema_id].data.decode(),
                        rihs01=rec.metadata.get('topic_type_hash', '') or 'RIHS01_',
                        offered_qos_profiles=qos)
                conns[rec.id] = conn
                counts[rec.topic] = 0
            elif isinstance(rec, Message) and rec.channel_id in conns:
                conn = conns[rec.channel_id]
                writer.write(conn, rec.log_time, rec.data)
                counts[conn.topic] += 1
        writer.close()
        if not conns:
            raise ValueError(f'{src}: no topic is readable (the first chunk never reached '
                             'the disk)')
        os.replace(out_dir / f'{src.stem}.mcap', src)
        os.replace(out_dir / 'metadata.yaml', bag / 'metadata.yaml')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return counts


def run(args: Any) -> int:
    """Run ``gear-vib bag-reindex`` (arguments of :func:`gear_vib_sim.apps.cli.build_parser`)."""
    import sys
    try:
        counts = reindex(args.bag)
    except (OSError, ValueError) as exc:
        print(f'gear-vib bag-reindex: {exc}', file=sys.stderr)
        return 2
    if not args.quiet:
        print('gear-vib bag-reindex: ' + ', '.join(f'{t} {n}' for t, n in counts.items()),
              file=sys.stderr)
    return 0

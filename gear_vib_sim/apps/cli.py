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
``gear-vib``: the command line for people without ROS experience.

Subcommands share the parameter contract of the ROS nodes (:mod:`gear_vib_sim.physics.params`):
``--params-file F`` reads a ROS 2 parameter YAML file (``config/gear_pair.yaml``) and
``-p name:=value`` overrides one parameter, with the same syntax as ``ros2 run``.

    gear-vib stiffness [--params-file F] [-p name:=value ...] [--json] [--table3]
                       [--fem [--fem-plane strain|stress]] [--fem-plot PNG]
    gear-vib params [--markdown]
    gear-vib simulate [--params-file F] [-p name:=value ...] --duration S --out PATH ...
                      [--channels A,B] [--dtype float32] [--chunk-s S] [--t0-ns NS]
                      [--monitor] [--monitor-params F]
    gear-vib dataset SPEC.yaml --out DIR [--workers N | --scheduler tcp://HOST:PORT]
                     [--dry-run] [--quiet]
    gear-vib indicators FILE.npz [--channel C] [--baseline HEALTHY.npz] [--ser-harmonic H]
                        [--tsa-angle A] [--revs FIRST:END] [--json]
    gear-vib figures --out DIR [--update-doc FILE.md]
    gear-vib simulator [--ros-args ...]
    gear-vib monitor [--ros-args ...]
    gear-vib demo [--duration S] [--real-time-factor R]
    gear-vib record --out DIR [--namespace NS] [--topics A,B] [--duration S]
    gear-vib play BAG [--rate R] [--clock [HZ]] [--topics A,B] [--start-offset S]
                      [--wait-for-subscribers] [--loop]
    gear-vib bag-reindex DIR
    gear-vib fleet FLEET.yaml [--watch] [--processes K] [--aggregator-config]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Callable, Sequence


from ..physics.params import load_params_file, ParameterError, parse_overrides, resolve

__all__ = ['main', 'build_parser', 'params_from_args']


def _add_param_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--params-file', metavar='F', action='append', default=[],
                        help='ROS 2 parameter YAML file (may be given more than once)')
    parser.add_argument('-p', '--param', metavar='NAME:=VALUE', action='append', default=[],
                        dest='params', help='set one parameter, as ros2 run -p does')


def params_from_args(args: argparse.Namespace, node_name: str | None = None) -> dict[str, Any]:
    """Defaults, then each --params-file in order, then the -p overrides, all checked."""
    base: dict[str, Any] = {}
    for path in args.params_file:
        base.update(load_params_file(path, node_name))
    return resolve(parse_overrides(args.params), base)


Command = Callable[[argparse.Namespace], int]


# -- stiffness --------------------------------------------------------------------------
def _stiffness_report(values: dict[str, Any], points_per_mesh: int,
                      with_table3: bool) -> dict[str, Any]:
    from ..physics.geometry import GearPair
    from ..physics.stiffness import Crack, MeshStiffness, summarize_pair

    pair = GearPair.from_params(values)
    model = MeshStiffness(pair, Crack.from_params(values))
    cracked = not model.crack.is_healthy
    curve = model.curve(points_per_mesh)
    single = summarize_pair(model, cracked)
    report: dict[str, Any] = {
        'contact_ratio': pair.contact_ratio,
        'mesh_frequency_hz': pair.mesh_frequency_hz(values['pinion_speed_rpm']),
        'cracked': cracked,
        'single_pair': {'min': single.min, 'max': single.max, 'mean': single.mean,
                        'single_contact_min': single.single_min,
                        'single_contact_mean': single.single_mean},
        'mesh': {'min': float(curve.total.min()), 'max': float(curve.total.max()),
                 'mean': float(curve.total.mean())},
        'points_per_mesh': points_per_mesh,
        'geometry_mm': {
            'pinion_base_radius': pair.pinion.base_radius * 1e3,
            'gear_base_radius': pair.gear.base_radius * 1e3,
            'pinion_root_radius': pair.pinion.root_radius * 1e3,
            'gear_root_radius': pair.gear.root_radius * 1e3,
            'base_pitch': pair.base_pitch * 1e3,
            'path_of_contact': pair.path_length * 1e3,
        },
    }
    if cracked:
        healthy = summarize_pair(model, False)
        report['single_pair_healthy'] = {'min': healthy.min, 'max': healthy.max,
                                         'mean': healthy.mean}
    if with_table3:
        from ..physics.paper import table3
        report['fillet_foundation_theta_f'] = values['fillet_foundation_theta_f']
        report['table3_by_theta_f'] = {}
        for rule in ('flank', 'rack'):
            v = dict(values, fillet_foundation_theta_f=rule)
            pr = GearPair.from_params(v)
            report['table3_by_theta_f'][rule] = {
                'theta_f_rad': [pr.pinion.foundation_angle, pr.gear.foundation_angle],
                'rows': [{
                    'case': r.case.name, 'fem': r.case.fem, 'paper': r.case.paper,
                    'ours': r.ours, 'fem_ratio': r.fem_ratio, 'paper_ratio': r.paper_ratio,
                    'ours_ratio': r.ours_ratio, 'ours_tip': r.tip,
                    'ours_tip_ratio': r.tip_ratio,
                    'ours_single_contact_mean': r.summary.single_mean,
                    'ours_path_min': r.summary.min, 'ours_path_mean': r.summary.mean}
                    for r in table3(v)]}
        report['table3'] = report['table3_by_theta_f'][values['fillet_foundation_theta_f']][
            'rows']
    return report


def _print_stiffness(report: dict[str, Any]) -> None:
    g = report['geometry_mm']
    print(f"contact ratio        {report['contact_ratio']:.4f}")
    print(f"mesh frequency       {report['mesh_frequency_hz']:.2f} Hz")
    print(f"base radii           {g['pinion_base_radius']:.4f} / {g['gear_base_radius']:.4f} mm"
          f"   root radii {g['pinion_root_radius']:.4f} / {g['gear_root_radius']:.4f} mm")
    print(f"base pitch           {g['base_pitch']:.4f} mm   path of contact "
          f"{g['path_of_contact']:.4f} mm")
    label = 'cracked pinion tooth' if report['cracked'] else 'healthy'
    sp, ms = report['single_pair'], report['mesh']
    print(f"single pair ({label}), N/m: min {sp['min']:.4e}  max {sp['max']:.4e}  "
          f"mean {sp['mean']:.4e}")
    print(f"   single-contact zone:        min {sp['single_contact_min']:.4e}  "
          f"mean {sp['single_contact_mean']:.4e}")
    if 'single_pair_healthy' in report:
        h = report['single_pair_healthy']
        print(f"single pair (healthy), N/m:    min {h['min']:.4e}  max {h['max']:.4e}  "
              f"mean {h['mean']:.4e}")
    print(f"mesh over a revolution, N/m:   min {ms['min']:.4e}  max {ms['max']:.4e}  "
          f"mean {ms['mean']:.4e}   ({report['points_per_mesh']} points per mesh period)")
    if 'table3' in report:
        print('\nTable 3: stiffness of one tooth pair, N/m. ours: minimum over the '
              'single-tooth-contact zone (the compared statistic);\ntip: the pair with the '
              'pinion tooth loaded at its tip, where a crack lowers it most.')
        chosen = report['fillet_foundation_theta_f']
        for rule, block in report['table3_by_theta_f'].items():
            tf = block['theta_f_rad']
            mark = 'the parameter value' if rule == chosen else 'the other choice'
            print(f'\nfillet_foundation_theta_f = {rule} (theta_f {tf[0]:.4f} / {tf[1]:.4f} '
                  f'rad, pinion / gear; {mark})')
            print(f"{'case':34s} {'FEM':>9s} {'paper':>9s} {'ours':>9s}  "
                  f"{'FEM/h':>6s} {'paper/h':>7s} {'ours/h':>6s}  {'ours-paper':>10s}  "
                  f"{'tip':>9s} {'tip/h':>6s}")
            for r in block['rows']:
                print(f"{r['case']:34s} {r['fem']:9.3e} {r['paper']:9.3e} {r['ours']:9.3e}  "
                      f"{r['fem_ratio']:6.3f} {r['paper_ratio']:7.3f} {r['ours_ratio']:6.3f}  "
                      f"{100 * (r['ours'] / r['paper'] - 1):+9.1f}%  "
                      f"{r['ours_tip']:9.3e} {r['ours_tip_ratio']:6.3f}")


def _cmd_stiffness(args: argparse.Namespace) -> int:
    values = params_from_args(args)
    report = _stiffness_report(values, args.points_per_mesh, args.table3)
    if args.fem:
        from .fem_report import fem_report
        report['fem'] = fem_report(values, args.table3, args.fem_plane)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_stiffness(report)
        if args.fem:
            from .fem_report import print_fem_report
            print_fem_report(report['fem'])
    if args.fem_plot:
        from .fem_report import plot_fem
        plot_fem(values, args.fem_plot)
    return 0


# -- simulate / indicators -------------------------------------------------------------
def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..physics.equations import CHANNELS
    from ..physics.params import DEFAULT_CHANNELS
    from .streaming import simulate_to, writer_for

    values = params_from_args(args)
    outs = [str(o) for o in args.out]
    if args.channels:
        channels = [c.strip() for c in args.channels.split(',') if c.strip()]
    elif all(o.lower().endswith('.npz') for o in outs):
        channels = list(CHANNELS)
    else:
        channels = list(DEFAULT_CHANNELS)
    unknown = [c for c in channels if c not in CHANNELS]
    if unknown:
        raise ParameterError('--channels', f'unknown channel(s) {", ".join(unknown)}; known: '
                             f'{", ".join(CHANNELS)}')
    writers = [writer_for(o, compress=args.compress) for o in outs]
    if args.monitor or args.monitor_params:
        _add_monitor(values, args, writers)

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f'\rsimulated {done / total * args.duration:.1f} / {args.duration:g} s',
                  end='', file=sys.stderr)

    try:
        info = simulate_to(values, channels, args.duration, writers, chunk_s=args.chunk_s,
                           dtype=args.dtype, t0_ns=args.t0_ns, progress=progress)
    except (OSError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        print(f'\ngear-vib simulate: {exc}', file=sys.stderr)
        return 2
    if not args.quiet:
        print(f'\nwrote {", ".join(outs)}: {len(info.channels)} channels x {info.samples} '
              f'samples at {info.sample_rate_hz:g} Hz', file=sys.stderr)
    return 0


def _add_monitor(values: dict[str, Any], args: argparse.Namespace, writers: list) -> None:
    """Give every bag of simulate --monitor the monitor's topics (apps/bag_monitor.py)."""
    from .bag import BagWriter
    from .bag_monitor import monitor_config
    from ..signal_processing.monitor_config import check_param, MONITOR_TABLE
    bags = [w for w in writers if isinstance(w, BagWriter)]
    if not bags:
        raise ParameterError('--monitor', 'needs a bag among the --out paths')
    given = {}
    for path in args.monitor_params:
        given.update(load_params_file(path, 'monitor', specs=MONITOR_TABLE,
                                      check=check_param))
    config = monitor_config(values, given)
    for w in bags:
        w.monitor = config


def _num(value: float | None, fmt: str) -> str:
    """Format a number, or say 'not defined' for None (a degenerate residual)."""
    return 'not defined' if value is None else format(value, fmt)


def _cmd_indicators(args: argparse.Namespace) -> int:
    from .recording import load_recording
    from .report import indicator_report

    try:
        rec = load_recording(args.file)
        base = load_recording(args.baseline) if args.baseline else None
        harmonics = [int(h) for h in args.harmonics.split(',')]
        revs = None
        if args.revs:
            try:
                first, end = (int(v) for v in args.revs.split(':'))
            except ValueError:
                raise ValueError(f'--revs must be FIRST:END (two integers), got {args.revs!r}')
            revs = (first, end)
        report = indicator_report(rec, args.channel, harmonics, args.sidebands, base,
                                  ser_harmonic=args.ser_harmonic, tsa_angle=args.tsa_angle,
                                  revs=revs)
    except (OSError, ValueError) as exc:
        print(f'gear-vib: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False))
        return 0
    u = report['unit']
    print(f"{report['channel']} [{u}], {report['duration_s']:.3f} s at "
          f"{report['sample_rate_hz']:g} Hz, mesh {report['mesh_frequency_hz']:.2f} Hz, "
          f"TSA over {report['revolutions_averaged']} revolutions")
    raw, res = report['raw'], report['tsa_residual']
    print(f"raw signal:    RMS {raw['rms']:.4e}  kurtosis {_num(raw['kurtosis'], '.3f')}  "
          f"crest factor {_num(raw['crest_factor'], '.3f')}")
    print(f"TSA residual:  RMS {res['rms']:.4e}  kurtosis {_num(res['kurtosis'], '.3f')}")
    if 'method2_residual' in report:
        m2 = report['method2_residual']
        print(f"Method 2:      RMS {m2['rms']:.4e}  kurtosis {_num(m2['kurtosis'], '.3f')} "
              '(minus the baseline recording)')
    print(f"FM0 {_num(report['fm0'], '.4f')}   FM4 {_num(report['fm4'], '.3f')}   "
          f"SER(h{report['ser_harmonic']}) {_num(report['ser'], '.4e')}")
    for line in report['lines']:
        side = '  '.join(f"{sb['k']:+d}: {sb['amplitude']:.3e}" for sb in line['sidebands'])
        print(f"  {line['mesh_hz']:8.1f} Hz  {line['mesh_amplitude']:.4e}   sidebands {side}")
    return 0


# -- figures ----------------------------------------------------------------------------
def _cmd_figures(args: argparse.Namespace) -> int:
    try:
        from .figures import make_figures
        import matplotlib  # noqa: F401
    except ImportError as exc:
        print(f'gear-vib figures: matplotlib is missing ({exc}); install the plot extra: '
              "pip install 'gear_vib_sim[plot]' (scripts/setup does)", file=sys.stderr)
        return 1

    def log(message: str) -> None:
        if not args.quiet:
            print(f'gear-vib figures: {message}', file=sys.stderr)

    try:
        make_figures(args.out, doc=args.update_doc, log=log)
    except (OSError, ValueError) as exc:
        print(f'gear-vib figures: {exc}', file=sys.stderr)
        return 2
    return 0


# -- dataset ----------------------------------------------------------------------------
def _add_dataset_command(sub) -> None:
    ds = sub.add_parser('dataset', help='a labelled data set: a sweep of runs from a spec, '
                                        'on a dask cluster, with a Parquet manifest '
                                        '(docs/datasets.md; needs the [dataset] extra)')
    ds.add_argument('spec', metavar='SPEC.yaml', help='the sweep (config/dataset_example.yaml)')
    ds.add_argument('--out', required=True, metavar='DIR',
                    help='directory of the data set; a rerun into it does the missing runs')
    where = ds.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=None, metavar='N',
                       help='worker processes of a local dask cluster (default: one per '
                            'core); 0 runs the runs one after the other in this process')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='a running dask scheduler; DIR must be the same path on its '
                            'workers')
    ds.add_argument('--dry-run', action='store_true',
                    help='check the spec and list its runs; write nothing')
    ds.add_argument('--quiet', action='store_true', help='no progress bar, no news')
    ds.set_defaults(func=_cmd_dataset)


def _cmd_dataset(args: argparse.Namespace) -> int:
    for var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(var, '1')        # before numpy loads, as the nodes do
    try:
        from .dataset.spec import load_spec
        from .dataset.sweep import run_sweep
    except ImportError as exc:
        print(f'gear-vib dataset: {exc}; install the dataset extra: pip install '
              "'gear_vib_sim[dataset]' (scripts/setup does)", file=sys.stderr)
        return 1
    spec = load_spec(args.spec)
    if args.dry_run:
        for run in spec.runs:
            varied = {k: v for k, v in run.values.items()
                      if any(v != r.values[k] for r in spec.runs)}
            print(run.name, json.dumps({**varied, **run.labels}))
        print(f'{len(spec.runs)} runs, formats {", ".join(spec.formats)}', file=sys.stderr)
        return 0
    log = (lambda line: None) if args.quiet else None
    try:
        result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                           progress=not args.quiet, log=log)
    except KeyboardInterrupt:
        print('\ngear-vib dataset: interrupted; the same command again does the runs not '
              'yet complete', file=sys.stderr)
        return 130
    if not args.quiet:
        print(f'gear-vib dataset: wrote {result.manifest}: {result.runs} runs, {result.ran} '
              f'run now, {result.resumed} complete before, {result.failed} failed',
              file=sys.stderr)
    return 1 if result.failed else 0


# -- ROS nodes --------------------------------------------------------------------------
def _imported(module: str, what: str, extras: str) -> Any:
    """
    Return the imported ``module``, or None after telling which extra it needs.

    ``what`` names the missing libraries, ``extras`` the pip extras that bring them.
    """
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        print(f'gear-vib: {what} is missing ({exc}); install the {extras.replace(",", " and ")}'
              f" extra{'s' if ',' in extras else ''}: pip install 'gear_vib_sim[{extras}]' "
              '(scripts/setup does)', file=sys.stderr)
        return None


def _cmd_node(module: str) -> Command:
    def run(args: argparse.Namespace) -> int:
        node = _imported(f'gear_vib_sim.ros.{module}', 'the ROS 2 client library', 'ros')
        return 1 if node is None else node.main(['gear-vib'] + list(args.ros_args))
    return run


# -- demo -------------------------------------------------------------------------------
def _add_demo_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--duration', type=float, default=75.0, metavar='S',
                        help='wall-clock length of the run in seconds (default 75)')
    parser.add_argument('--real-time-factor', type=float, default=2.0, metavar='R',
                        help='simulated seconds per wall second (default 2)')
    parser.add_argument('--noise', type=float, default=20.0, metavar='A',
                        help='measurement noise of the accelerometer, m/s^2 (default 20)')
    parser.add_argument('--crack-depth', type=float, default=1.5e-3, metavar='M',
                        help='crack depth q0 in m; the crack grows along the width, then to '
                             'this depth at the other face (default 1.5e-3)')
    parser.add_argument('--namespace', default='/gear_vib_demo',
                        help='ROS namespace of both nodes (default /gear_vib_demo)')
    parser.add_argument('--interval', type=float, default=1.0, metavar='S',
                        help='seconds between two lines of the live view (default 1)')


def _cmd_demo(args: argparse.Namespace) -> int:
    demo = _imported('gear_vib_sim.apps.demo', 'the ROS 2 client library', 'ros')
    return 1 if demo is None else demo.run(args)


# -- aggregator-config ------------------------------------------------------------------
def _cmd_aggregator(args: argparse.Namespace) -> int:
    from .aggregator import aggregator_yaml
    try:
        text = aggregator_yaml(args.namespaces, path=args.path, timeout_s=args.timeout)
    except ValueError as exc:
        print(f'gear-vib aggregator-config: {exc}', file=sys.stderr)
        return 2
    print(text, end='')
    return 0


# -- params -----------------------------------------------------------------------------
def _cmd_params(args: argparse.Namespace) -> int:
    from ..physics.params import SIMULATOR_SPECS, SPECS
    from ..signal_processing.monitor_config import MONITOR_TABLE
    table = {'model': SPECS, 'simulator': {**SPECS, **SIMULATOR_SPECS},
             'monitor': MONITOR_TABLE}[args.node]

    def rng(spec):
        lo = '' if spec.low is None else f'{spec.low:g}'
        hi = '' if spec.high is None else f'{spec.high:g}'
        return f'[{lo}, {hi}]'

    if args.markdown:
        print('| name | default | unit | range | runtime | description |')
        print('|---|---|---|---|---|---|')
        for spec in table.values():
            runtime = 'yes' if spec.runtime else f'read-only: {spec.why_fixed}'
            print(f'| `{spec.name}` | {spec.default!r} | {spec.unit} | {rng(spec)} | '
                  f'{runtime} | {spec.description} |')
    else:
        for spec in table.values():
            print(f'{spec.name:34s} {spec.default!r:>10}  {spec.unit:7s} {rng(spec):18s} '
                  f'{spec.description}')
    return 0


# -- record / play (ROS 2 bags on a live graph) -----------------------------------------
def _cmd_bag(module: str) -> Command:
    def run(args: argparse.Namespace) -> int:
        mod = _imported(f'gear_vib_sim.apps.{module}', 'the ROS 2 client library or rosbags',
                        'ros,data')
        return 1 if mod is None else mod.run(args)
    return run


def _add_bag_commands(sub: Any) -> None:
    rec = sub.add_parser('record', help='record live topics into a ROS 2 bag (MCAP), as '
                                        'ros2 bag record does (needs the [ros] extra)')
    rec.add_argument('--out', required=True, metavar='DIR', help='new bag directory')
    rec.add_argument('--namespace', default='', metavar='NS',
                     help='namespace that relative topic names are resolved in')
    rec.add_argument('--topics', default='', metavar='A,B,...',
                     help='topics to record (default: vibration,fault_state,/diagnostics,'
                          'alarm)')
    rec.add_argument('--duration', type=float, default=None, metavar='S',
                     help='stop S seconds after the first message (default: at Ctrl-C)')
    rec.add_argument('--quiet', action='store_true')
    rec.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=[],
                     type=str, help='arguments for ROS, e.g. --ros-args -p use_sim_time:=true')
    rec.set_defaults(func=_cmd_bag('record'))

    pl = sub.add_parser('play', help='publish a ROS 2 bag at its recorded rate, as ros2 bag '
                                     'play does (needs the [ros] extra)')
    pl.add_argument('bag', metavar='BAG', help='bag directory (with metadata.yaml)')
    pl.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    pl.add_argument('--clock', type=float, nargs='?', const=40.0, default=None,
                    metavar='HZ', help='publish /clock at HZ (default 40) with the bag time')
    pl.add_argument('--topics', default='', metavar='A,B,...',
                    help='play only these topics (default: all)')
    pl.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                    help="start S seconds after the bag's first message")
    pl.add_argument('--delay', type=float, default=0.0, metavar='S',
                    help='wait S seconds before the first message (subscribers discover '
                         'the publishers meanwhile)')
    pl.add_argument('--wait-for-subscribers', action='store_true',
                    help='publish nothing before every topic (and /clock) has a matched '
                         'subscriber')
    pl.add_argument('--loop', action='store_true', help='play again from the start')
    pl.add_argument('--quiet', action='store_true')
    pl.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=[],
                    type=str)
    pl.set_defaults(func=_cmd_bag('play'))

    ri = sub.add_parser('bag-reindex', help='make a bag cut off by a crash complete again '
                                            '(its whole MCAP chunks, metadata.yaml)')
    ri.add_argument('bag', metavar='DIR')
    ri.add_argument('--quiet', action='store_true')
    ri.set_defaults(func=_cmd_bag('bag_reindex'))


# -- entry point ------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='gear-vib', description='Synthetic vibration of a cracked spur gear pair '
        '(Chen & Shao 2011) and its monitoring.')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    st = sub.add_parser('stiffness', help='mesh stiffness of the gear pair (Table 3 with '
                                          '--table3)')
    _add_param_args(st)
    st.add_argument('--json', action='store_true', help='print one JSON object')
    st.add_argument('--table3', action='store_true',
                    help="compare with the paper's Table 3 (FEM, paper, ours)")
    st.add_argument('--fem', action='store_true',
                    help='check against a 2-D finite-element model of the gear bodies '
                         "(needs the 'fem' extra; docs/fem.md)")
    st.add_argument('--fem-plane', choices=('strain', 'stress'), default='strain',
                    help='plane strain (default) or plane stress for --fem')
    st.add_argument('--fem-plot', metavar='PNG', help='draw the FE mesh and pair curves '
                                                      '(docs/fem.png; needs plot and fem)')
    st.add_argument('--points-per-mesh', type=int, default=64, metavar='N',
                    help='angular resolution of the mesh curve (default 64)')
    st.set_defaults(func=_cmd_stiffness)

    sm = sub.add_parser('simulate', help='simulate a run and stream it to disk: a ROS 2 bag '
                                         '(MCAP), an HDF5 file or an .npz file')
    _add_param_args(sm)
    sm.add_argument('--duration', type=float, required=True, metavar='S',
                    help='simulated seconds')
    sm.add_argument('--out', required=True, action='append', metavar='PATH',
                    help='FILE.npz (held in memory: short runs), FILE.h5 (HDF5, chunked, '
                         'compressed) or BAG_DIR (anything else: a new rosbag2 directory '
                         'in MCAP storage); may be given more than once')
    sm.add_argument('--channels', default='', metavar='A,B,...',
                    help='channels to write besides time_s and pinion_angle (default: all '
                         "for .npz only, else the simulator node's channels parameter)")
    sm.add_argument('--dtype', choices=('float64', 'float32'), default='float64',
                    help='sample type in .h5/.npz (time_s and pinion_angle stay float64; '
                         'a bag is float64 by its message type)')
    sm.add_argument('--chunk-s', type=float, default=1.0, metavar='S',
                    help='simulated seconds computed and written at a time, rounded to '
                         'whole messages (default 1); the samples do not depend on it')
    sm.add_argument('--t0-ns', type=int, default=0, metavar='NS',
                    help='ROS time of the first sample in ns (default 0)')
    sm.add_argument('--compress', action='store_true', help='.npz: np.savez_compressed')
    sm.add_argument('--monitor', action='store_true',
                    help="bags also hold the monitor's /diagnostics, alarm and indicators "
                         'topics, computed from the same samples')
    sm.add_argument('--monitor-params', action='append', default=[], metavar='F',
                    help="the monitor's parameter YAML (config/monitor.yaml); implies "
                         '--monitor')
    sm.add_argument('--quiet', action='store_true')
    sm.set_defaults(func=_cmd_simulate)

    _add_dataset_command(sub)

    ic = sub.add_parser('indicators', help='RMS, kurtosis, sidebands, ... of a recording')
    ic.add_argument('file', metavar='FILE.npz')
    ic.add_argument('--channel', default='pinion_y_accel')
    ic.add_argument('--harmonics', default='1,2,3,4', metavar='H,H,...')
    ic.add_argument('--sidebands', type=int, default=3, metavar='N')
    ic.add_argument('--ser-harmonic', type=int, default=1, metavar='H',
                    help='mesh harmonic of the Sideband Energy Ratio (default 1)')
    ic.add_argument('--tsa-angle', default='once_per_rev', choices=('once_per_rev', 'shaft'),
                    help='TSA on the angle read once per revolution (classical, default) or '
                         'on the angle of every sample')
    ic.add_argument('--revs', metavar='FIRST:END',
                    help='average only revolutions FIRST..END-1 (a monitor window)')
    ic.add_argument('--baseline', metavar='HEALTHY.npz',
                    help="healthy recording at the same operating point: adds the paper's "
                         "'Method 2' residual")
    ic.add_argument('--json', action='store_true')
    ic.set_defaults(func=_cmd_indicators)

    fg = sub.add_parser('figures', help="the paper's figures: PNG, CSV data and a page "
                                        '(index.md) with captions (needs the [plot] extra)')
    fg.add_argument('--out', required=True, metavar='DIR', help='directory to write to')
    fg.add_argument('--update-doc', metavar='FILE.md',
                    help='also refresh the generated-figures block of this Markdown file '
                         '(docs/validation.md), linking the figures in DIR')
    fg.add_argument('--quiet', action='store_true')
    fg.set_defaults(func=_cmd_figures)

    si = sub.add_parser('simulator', help='run the simulator ROS 2 node (needs the [ros] '
                                          'extra); arguments after it go to ROS, e.g. '
                                          '--ros-args -p crack_depth_m:=1e-3',
                        add_help=False)
    si.add_argument('ros_args', nargs=argparse.REMAINDER)
    si.set_defaults(func=_cmd_node('simulator_node'))

    mo = sub.add_parser('monitor', help='run the monitor ROS 2 node (needs the [ros] extra); '
                                        'arguments after it go to ROS, e.g. --ros-args -p '
                                        'channel:=pinion_y_accel', add_help=False)
    mo.add_argument('ros_args', nargs=argparse.REMAINDER)
    mo.set_defaults(func=_cmd_node('monitor_node'))

    de = sub.add_parser('demo', help='live demo: simulator and monitor nodes, a crack growing '
                                     'from healthy to through the width (needs the [ros] extra)')
    _add_demo_args(de)
    de.set_defaults(func=_cmd_demo)

    ag = sub.add_parser('aggregator-config', help='diagnostic_aggregator parameters that '
                                                  'group the monitors of these namespaces')
    ag.add_argument('namespaces', nargs='+', metavar='NAMESPACE')
    ag.add_argument('--path', default='Gearboxes', help='top group (default Gearboxes)')
    ag.add_argument('--timeout', type=float, default=5.0, metavar='S',
                    help='an item goes stale after S seconds without a status (default 5)')
    ag.set_defaults(func=_cmd_aggregator)

    pa = sub.add_parser('params', help='list every parameter: default, unit, range')
    pa.add_argument('--markdown', action='store_true', help='as a Markdown table')
    pa.add_argument('--node', choices=('model', 'simulator', 'monitor'), default='model',
                    help="the model's parameters (default), or every parameter a node "
                         'declares')
    pa.set_defaults(func=_cmd_params)
    _add_bag_commands(sub)
    return parser


NODE_COMMANDS = {'simulator': 'simulator_node', 'monitor': 'monitor_node'}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in NODE_COMMANDS:  # everything after it belongs to ROS
        return _cmd_node(NODE_COMMANDS[argv[0]])(argparse.Namespace(ros_args=argv[1:]))
    if argv and argv[0] == 'fleet':        # its own options (gear_vib_sim.apps.fleet)
        from .fleet import main as fleet_main
        return fleet_main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ParameterError as exc:
        print(f'gear-vib: invalid parameter {exc.name}: {exc.reason}', file=sys.stderr)
        return 2
    except BrokenPipeError:              # the reader left (gear-vib params | head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == '__main__':
    sys.exit(main())

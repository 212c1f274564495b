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
The live demo (gear-vib demo, ./scripts/demo) and the launch file.

The launch file cannot run here (launch is not on PyPI): it is executed against stand-ins
of the launch / launch_ros classes it uses, which record their arguments, and the result
is checked against setup.py and the parameter contract.
"""
import ast
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time
import types

from gear_vib_sim.physics.params import ALL_SPECS, check_value, SIMULATOR_SPECS, SPECS
from gear_vib_sim.signal_processing.monitor_config import (check_param, MONITOR_PARAMS,
                                                           MONITOR_TABLE)
import pytest

from rosutil import node_env, ROOT

LAUNCH = ROOT / 'launch' / 'gear_vib_demo.launch.py'
LIVE = re.compile(r'^\s*\d+\.\d\s+[\d.]+\s+[\d.]+\s+\d+ ')
pytestmark = pytest.mark.timeout(180)


# -- launch file ---------------------------------------------------------------------------
class Recorded:
    """Stands in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_modules() -> dict:
    names = {
        'launch': ['LaunchDescription'],
        'launch.actions': ['DeclareLaunchArgument'],
        'launch.substitutions': ['LaunchConfiguration', 'PathJoinSubstitution'],
        'launch_ros.actions': ['Node'],
        'launch_ros.parameter_descriptions': ['ParameterValue'],
        'launch_ros.substitutions': ['FindPackageShare'],
    }
    mods = {}
    for mod, classes in names.items():
        m = types.ModuleType(mod)
        for c in classes:
            setattr(m, c, type(c, (Recorded,), {}))
        mods[mod] = m
    mods['launch_ros'] = types.ModuleType('launch_ros')
    return mods


def test_launch_file_starts_both_executables_with_known_parameters(monkeypatch):
    source = LAUNCH.read_text()
    compile(source, str(LAUNCH), 'exec')
    tree = ast.parse(source)
    imported = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names}
    stubs = _stub_modules()
    assert imported == {(mod, c) for mod, m in stubs.items() for c in vars(m)
                        if isinstance(getattr(m, c), type)}
    for name, mod in stubs.items():
        monkeypatch.setitem(sys.modules, name, mod)
    scope = {'__name__': 'launch_file'}
    exec(compile(source, str(LAUNCH), 'exec'), scope)      # noqa: S102 - our own file
    ld = scope['generate_launch_description']()
    actions = ld.args[0]
    declared = {a.args[0]: a.kwargs['default_value'] for a in actions
                if type(a).__name__ == 'DeclareLaunchArgument'}
    nodes = {a.kwargs['executable']: a for a in actions if type(a).__name__ == 'Node'}
    setup = (ROOT / 'setup.py').read_text()
    assert set(nodes) == {'simulator', 'monitor'}
    own = {'simulator': set(SPECS) | set(SIMULATOR_SPECS), 'monitor': set(MONITOR_PARAMS)}
    for exe, node in nodes.items():
        kw = node.kwargs
        assert kw['package'] == 'gear_vib_sim' and kw['name'] == exe
        assert f"'{exe} = gear_vib_sim.ros.{exe}_node:main'" in setup
        assert type(kw['namespace']).__name__ == 'LaunchConfiguration'
        files = [p for p in kw['parameters'] if type(p).__name__ == 'PathJoinSubstitution']
        for f in files:
            parts = f.args[0]
            assert parts[0].args == ('gear_vib_sim',) and parts[1] == 'config'
            assert (ROOT / 'config' / parts[2]).is_file(), parts[2]
        values = [p for p in kw['parameters'] if isinstance(p, dict)]
        assert len(values) == 1 and values[0]
        for name, pv in values[0].items():
            assert name in own[exe], (exe, name)
            assert pv.kwargs['value_type'] is {**ALL_SPECS, **MONITOR_TABLE}[name].kind, name
            arg = pv.args[0].args[0]
            assert arg in declared, name
            # the argument's default text
            default = {**ALL_SPECS, **MONITOR_TABLE}[name].kind(declared[arg])
            check = check_param if exe == 'monitor' else check_value
            assert check(name, default) == default, name
    assert 'namespace' in declared
    assert glob_installed('launch/*launch.py', LAUNCH)


def glob_installed(pattern: str, path: Path) -> bool:
    """setup.py installs files matching pattern to share/gear_vib_sim/launch."""
    return path.match(pattern.split('/')[-1]) and f"glob('{pattern}')" in (
        ROOT / 'setup.py').read_text()


# -- the demo ------------------------------------------------------------------------------
def _demo(*args: str) -> subprocess.Popen:
    gear_vib = Path(sys.executable).parent / 'gear-vib'
    return subprocess.Popen([str(gear_vib), 'demo', *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=node_env(), cwd=ROOT)


class Lines:
    """Reads a process's output in a thread, so that tests can wait with deadlines."""

    def __init__(self, proc: subprocess.Popen):
        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.thread.start()

    def _read(self, proc):
        for line in proc.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond(self.lines):
                return True
            time.sleep(0.05)
        return cond(self.lines)

    def text(self) -> str:
        return '\n'.join(self.lines)


def _child_pids(text: str) -> list[int]:
    return [int(p) for p in re.findall(r'\(pid (\d+)\) exit 0', text)]


def _gone(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as f:
            return f.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except OSError:
        return True


def test_demo_grows_a_crack_shows_it_live_and_summarises():
    proc = _demo('--duration', '24', '--real-time-factor', '4', '--namespace', '/t_demo')
    out = Lines(proc)
    code = proc.wait(timeout=120)
    out.thread.join(5)
    text = out.text()
    assert code == 0, text[-3000:]
    live = [ln for ln in out.lines if LIVE.match(ln)]
    assert len(live) >= 15, text[-3000:]
    assert 'both nodes are up' in text and 'crack growth starts' in text
    assert re.search(r'>> .*: OK -> (WARN|ERROR) \(raise\)', text), text[-3000:]
    summary = text[text.index('Summary (finished'):]
    assert re.search(r'first alarm at .* by \w+, crack [1-9]', summary), summary
    assert 'first ERROR at' in summary and 'final level ERROR' in summary, summary
    # best-effort delivery may drop a message when the machine stalls a process (the
    # simulator's start-up burst, or a loaded machine: 4 of 4684 once in a full suite
    # run): each is counted as a gap, the windows refill; nothing else may go wrong
    used = re.search(r'input: (\d+) of (\d+) messages used, bad input: (.*?);', summary)
    assert used and used.group(1) == used.group(2), summary
    bad = used.group(3)
    gaps = re.fullmatch(r'gap in the time channel (\d+)', bad)
    assert bad == 'none' or (gaps and int(gaps.group(1)) <= 0.002 * int(used.group(2))), \
        summary
    wc = [float(ln.split()[1]) for ln in live]
    assert wc[0] == 0.0 and wc[-1] >= 15.0 and wc == sorted(wc), wc
    pids = _child_pids(summary)
    assert len(pids) == 2 and all(_gone(p) for p in pids), summary


def test_demo_stops_both_nodes_cleanly_on_ctrl_c():
    proc = _demo('--duration', '60', '--real-time-factor', '3', '--namespace', '/t_demo_int')
    out = Lines(proc)
    try:
        assert out.wait(lambda ls: sum(bool(LIVE.match(x)) for x in ls) >= 3, 60), out.text()
        proc.send_signal(signal.SIGINT)       # what Ctrl-C in its terminal sends it
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    out.thread.join(5)
    text = out.text()
    assert code == 0, text[-3000:]
    assert 'Summary (interrupted (Ctrl-C)' in text, text[-2000:]
    assert 'Traceback' not in text, text[-3000:]
    pids = _child_pids(text)
    assert len(pids) == 2 and all(_gone(p) for p in pids), text[-1000:]


def test_scripts_demo_runs_gear_vib_demo():
    env = node_env()
    env.pop('GEAR_VIB_VENV', None)
    venv = Path(sys.executable).parent.parent
    if venv.resolve() != (ROOT / '.venv').resolve():
        env['GEAR_VIB_VENV'] = str(venv)
    res = subprocess.run([str(ROOT / 'scripts' / 'demo'), '--help'], capture_output=True,
                         text=True, env=env, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert 'usage: gear-vib demo' in res.stdout and '--real-time-factor' in res.stdout
    assert os.access(ROOT / 'scripts' / 'demo', os.X_OK)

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

"""Package metadata and architecture rules: what colcon, rosdep and a reviewer rely on."""
import ast
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / 'gear_vib_sim'
LAYERS = ('physics', 'signal_processing', 'ros', 'apps')      # bottom to top
ROS_MODULES = {'rclpy', 'std_msgs', 'std_srvs', 'sensor_msgs', 'diagnostic_msgs',
               'rcl_interfaces', 'geometry_msgs', 'builtin_interfaces', 'rosgraph_msgs',
               'launch', 'launch_ros', 'ament_index_python'}
# package.xml key of each imported ROS module (rosdep keys)
ROS_KEYS = {m: m for m in ROS_MODULES}


def modules():
    return sorted(p for p in PKG.rglob('*.py'))


def imports_of(path: Path) -> set[str]:
    """Top-level names of absolute imports (third-party and ROS)."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def package_imports(path: Path) -> set[str]:
    """gear_vib_sim subpackages (layers) a module imports, relative or absolute."""
    rel = path.relative_to(PKG).parts
    here = list(rel[:-1])
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)] if node.level > 1 else here
                parts = base + (node.module.split('.') if node.module else [])
                if not parts and node.names:        # from .. import x (x a subpackage)
                    parts = [node.names[0].name]
            elif node.module and node.module.startswith('gear_vib_sim.'):
                parts = node.module.split('.')[1:]
            else:
                continue
            if parts and parts[0] in LAYERS:
                out.add(parts[0])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split('.')
                if parts[0] == 'gear_vib_sim' and len(parts) > 1 and parts[1] in LAYERS:
                    out.add(parts[1])
    return out


def layer_of(path: Path) -> str | None:
    rel = path.relative_to(PKG).parts
    return rel[0] if len(rel) > 1 else None


def test_every_module_lives_in_a_layer():
    top = sorted(p.name for p in PKG.glob('*.py'))
    assert top == ['__init__.py', '_lazy.py'], top
    for sub in LAYERS:
        assert (PKG / sub / '__init__.py').is_file(), sub


@pytest.mark.parametrize('path', modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_run_one_way(path):
    """Imports run one way: applications -> ROS -> signal processing -> physics: never upwards."""
    layer = layer_of(path)
    if layer is None:
        assert not package_imports(path), path
        return
    allowed = set(LAYERS[:LAYERS.index(layer) + 1])
    assert package_imports(path) <= allowed, (
        f'{path.relative_to(PKG)} imports {package_imports(path) - allowed}')


@pytest.mark.parametrize('layer', ['physics', 'signal_processing'])
def test_the_core_imports_no_ros(layer):
    for f in sorted((PKG / layer).glob('*.py')):
        ros = imports_of(f) & ROS_MODULES
        assert not ros, f'{f.name} is core but imports {ros}'


def test_the_core_loads_without_ros_in_a_fresh_interpreter():
    """Importing every core module pulls in no ROS module (also not indirectly)."""
    code = ('import sys, importlib, pkgutil\n'
            'import gear_vib_sim.physics as p, gear_vib_sim.signal_processing as s\n'
            'for pkg in (p, s):\n'
            '    for m in pkgutil.iter_modules(pkg.__path__):\n'
            '        importlib.import_module(pkg.__name__ + "." + m.name)\n'
            f'bad = sorted(m for m in sys.modules if m.split(".")[0] in {sorted(ROS_MODULES)})\n'
            'print(",".join(bad))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.strip()
    assert out == '', f'core modules imported {out}'


def test_ros_node_files_hold_no_physics():
    """The ROS layer moves parameters and messages: no scipy, no physics helpers."""
    for f in (PKG / 'ros').glob('*.py'):
        assert 'scipy' not in imports_of(f), f'{f.name} imports scipy'


def test_subpackages_re_export_their_public_names():
    import importlib
    for layer in LAYERS:
        pkg = importlib.import_module(f'gear_vib_sim.{layer}')
        assert pkg.__doc__ and len(pkg.__doc__) > 100, layer
        for name in pkg.__all__:
            assert getattr(pkg, name) is not None, (layer, name)
        with pytest.raises(AttributeError, match='no attribute'):
            getattr(pkg, 'not_a_name')


def test_package_xml_declares_every_dependency_and_only_those():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == 'gear_vib_sim'
    assert root.find('export/build_type').text == 'ament_python'
    deps = {e.text for e in root.findall('exec_depend')}
    used = set()
    for f in modules():
        used |= imports_of(f) & ROS_MODULES
    used |= imports_of(ROOT / 'launch' / 'gear_vib_demo.launch.py') & ROS_MODULES
    want = {ROS_KEYS[m] for m in used} | {'ros2launch', 'python3-numpy', 'python3-scipy',
                                          'python3-yaml', 'python3-numba'}
    # third-party modules with a rosdep key (rosbags, mcap, dask, pyarrow and threadpoolctl
    # have none: pip extras only)
    for module, key in (('h5py', 'python3-h5py'), ('tqdm', 'python3-tqdm')):
        if any(module in imports_of(f) for f in modules()):
            want.add(key)
    assert deps == want, f'missing {want - deps}, unused {deps - want}'
    tests = {e.text for e in root.findall('test_depend')}
    assert {'ament_copyright', 'ament_flake8', 'ament_pep257', 'python3-pytest'} <= tests
    assert root.findtext('license') == 'Apache-2.0'
    assert (ROOT / 'LICENSE').read_text().startswith('\n                                 Apache')


def test_setup_installs_config_launch_and_executables():
    text = (ROOT / 'setup.py').read_text()
    for exe in ('gear-vib = gear_vib_sim.apps.cli:main',
                'simulator = gear_vib_sim.ros.simulator_node:main',
                'monitor = gear_vib_sim.ros.monitor_node:main'):
        assert f"'{exe}'" in text
    assert "glob('config/*.yaml')" in text and "glob('launch/*launch.py')" in text
    assert 'package_data' not in text
    cfg = (ROOT / 'setup.cfg').read_text()
    assert 'install_scripts=$base/lib/gear_vib_sim' in cfg
    assert (ROOT / 'resource' / 'gear_vib_sim').is_file()

"""Package metadata and architecture rules: what colcon, rosdep and a reviewer rely on."""
import ast
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / 'gear_vib_sim'
ROS_MODULES = {'rclpy', 'std_msgs', 'std_srvs', 'sensor_msgs', 'diagnostic_msgs', 'rcl_interfaces',
               'geometry_msgs', 'builtin_interfaces', 'launch', 'launch_ros'}
ROS_FILES = {'ros_params.py', 'node_main.py'}


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def test_package_xml_declares_every_ros_dependency():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == 'gear_vib_sim'
    assert root.find('export/build_type').text == 'ament_python'
    deps = {e.text for e in root.findall('exec_depend')}
    used = set()
    for f in PKG.glob('*.py'):
        used |= imports_of(f) & ROS_MODULES
    assert used <= deps, f'missing exec_depend: {used - deps}'
    assert {'python3-numpy', 'python3-scipy', 'python3-yaml'} <= deps


def test_the_core_imports_no_ros():
    for f in sorted(PKG.glob('*.py')):
        if f.name.endswith('_node.py') or f.name in ROS_FILES:
            continue
        ros = imports_of(f) & ROS_MODULES
        assert not ros, f'{f.name} is core but imports {ros}'


def test_node_files_hold_no_physics():
    """Node files may not import the numerical libraries' physics helpers directly."""
    for f in PKG.glob('*_node.py'):
        used = imports_of(f)
        assert 'scipy' not in used, f'{f.name} imports scipy: physics belongs in the core'


def test_setup_installs_config_and_executables():
    text = (ROOT / 'setup.py').read_text()
    assert "'simulator = gear_vib_sim.simulator_node:main'" in text
    assert "glob('config/*.yaml')" in text and 'resource/' in text
    cfg = (ROOT / 'setup.cfg').read_text()
    assert 'install_scripts=$base/lib/gear_vib_sim' in cfg
    assert (ROOT / 'resource' / 'gear_vib_sim').is_file()

"""The package as a ROS 2 user expects it: package.xml, setup.cfg, and what pip installs."""
from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from conftest import REPO

# Import name -> the package.xml key that provides it.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'mpl_toolkits': 'python3-matplotlib',
    'numba': 'python3-numba', 'mcap': 'python3-mcap-pip', 'rosbags': 'python3-rosbags-pip',
    'zstandard': 'python3-zstandard',
    # animate: Pillow, tqdm; imageio_ffmpeg is optional there (Debian's ffmpeg serves too).
    'PIL': 'python3-pil', 'tqdm': 'python3-tqdm', 'imageio_ffmpeg': 'ffmpeg',
    'distributed': 'python3-distributed-pip', 'pyarrow': 'python3-pyarrow-pip',
    'dask': 'python3-distributed-pip',   # dask[distributed]: distributed brings dask
    # The FMU extra (requirements-fmu.txt), imported by crane_sim/fmu only.
    'pythonfmu': 'python3-pythonfmu-pip', 'libcosimpy': 'python3-libcosimpy-pip',
}


EXTRAS = {'envs': 'requirements-envs.txt'}
"""Packages of crane_sim whose imports are an extra (a requirements file), not a ROS
dependency: nothing outside them imports it (test/envs checks the core and the nodes)."""


def _third_party_imports() -> set[str]:
    found = set()
    for path in (REPO / 'crane_sim').rglob('*.py'):
        if path.relative_to(REPO / 'crane_sim').parts[0] in EXTRAS:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split('.')[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != 'crane_sim'}


def test_package_xml_declares_every_import() -> None:
    root = ET.parse(REPO / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'crane_sim'
    assert root.find('export/build_type').text == 'ament_python'  # type: ignore[union-attr]
    depends = {e.text for e in root.findall('exec_depend')}
    missing = {m for m in _third_party_imports() if ROSDEP_KEYS.get(m, m) not in depends}
    assert not missing, f'imports without an exec_depend: {sorted(missing)}'


def test_setup_cfg_puts_scripts_where_ros2_run_looks() -> None:
    text = (REPO / 'setup.cfg').read_text()
    assert '[develop]\nscript_dir=$base/lib/crane_sim' in text
    assert '[install]\ninstall_scripts=$base/lib/crane_sim' in text


def test_wheel_carries_the_ament_index_config_and_launch(tmp_path: Path) -> None:
    subprocess.run([sys.executable, '-m', 'pip', 'wheel', '--no-deps',
                    '-q', '-w', str(tmp_path), str(REPO)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob('crane_sim-*.whl')
    names = zipfile.ZipFile(wheel).namelist()
    data = 'crane_sim-0.1.0.data/data/share/'
    for needed in ('ament_index/resource_index/packages/crane_sim', 'crane_sim/package.xml',
                   'crane_sim/config/paper_cycle.yaml',
                   'crane_sim/config/loads/paper_body_3.yaml'):
        assert data + needed in names, needed
    assert 'crane_sim/model/kernels.py' in names
    assert not any(n.startswith('test/') for n in names)
    entry = zipfile.ZipFile(wheel).read('crane_sim-0.1.0.dist-info/entry_points.txt').decode()
    for exe in ('dynamics', 'control_profiles', 'recorder', 'replay', 'crane-sim'):
        assert f'{exe} = crane_sim.' in entry


def test_extras_name_their_imports() -> None:
    for package, requirements in EXTRAS.items():
        wanted = {line.split('>')[0].split('=')[0].split('<')[0].strip().lower()
                  for line in (REPO / requirements).read_text().splitlines()
                  if line.strip() and not line.startswith('#')}
        found = set()
        for path in (REPO / 'crane_sim' / package).rglob('*.py'):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    found |= {a.name.split('.')[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    found.add(node.module.split('.')[0])
        own = {m for m in found if m not in sys.stdlib_module_names and m != 'crane_sim'}
        root = ET.parse(REPO / 'package.xml').getroot()
        ros = {e.text for e in root.findall('exec_depend')}
        missing = {m for m in own if m.lower() not in wanted and ROSDEP_KEYS.get(m, m) not in ros}
        assert 'gymnasium' in own or package != 'envs'
        assert not missing, f'{package}: imports neither in {requirements} nor package.xml'


def test_the_installed_requirements_are_consistent() -> None:
    # What scripts/bootstrap.sh installed (every requirements file at once) must satisfy every
    # installed package's own requirements: pip's resolver otherwise prints an ERROR line
    # during the set-up (fmpy >= 0.3.26 against the cmake pin of the rosidl build, issue 26).
    out = subprocess.run([sys.executable, '-m', 'pip', 'check'], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'No broken requirements found.' in out.stdout


def test_the_installed_versions_meet_the_requirements_files() -> None:
    # The venv holds what the requirements files ask (a pin changed since the set-up shows
    # here, before pip check can see it: run scripts/bootstrap.sh).
    from importlib.metadata import PackageNotFoundError, version

    from packaging.requirements import Requirement
    wrong = []
    for name in ('requirements.txt', 'requirements-dev.txt', 'requirements-fmu.txt',
                 'requirements-envs.txt'):
        for line in (REPO / name).read_text().splitlines():
            line = line.split('#')[0].strip()
            if not line:
                continue
            req = Requirement(line)
            try:
                found = version(req.name)
            except PackageNotFoundError:
                wrong.append(f'{name}: {req.name} is not installed')
                continue
            if req.specifier and not req.specifier.contains(found, prereleases=True):
                wrong.append(f'{name}: {req.name} {found} does not meet {req.specifier}')
    assert not wrong, '; '.join(wrong)

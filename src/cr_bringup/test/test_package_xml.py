"""Each package's package.xml lists exactly what its code imports (and its tests, as test
dependencies) and the packages whose executables it starts, so that rosdep and a full ROS 2
install see the real dependency graph.

Python modules map to rosdep keys by :data:`ROSDEP_KEYS`: a ROS package by its own name, a
system library by its ``python3-*`` key, and a library that only pip provides by rosdep's
``python3-*-pip`` convention. The standard library needs nothing.
"""
import ast
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

import pytest

SRC = Path(__file__).resolve().parents[2]

#: Python module (top level) -> rosdep key, where they differ.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'cv2': 'python3-opencv', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
    'websockets': 'python3-websockets', 'numba': 'python3-numba',
    'hypothesis': 'python3-hypothesis', 'pytest': 'python3-pytest',
    'zstandard': 'python3-zstandard', 'lz4': 'python3-lz4',
    # only on PyPI: rosdep's pip keys
    'mcap': 'python3-mcap-pip', 'mcap_ros2': 'python3-mcap-ros2-pip',
    'foxglove': 'python3-foxglove-sdk-pip', 'ray': 'python3-ray-pip',
    'pettingzoo': 'python3-pettingzoo-pip', 'gymnasium': 'python3-gymnasium-pip',
    'optuna': 'python3-optuna-pip',
}
#: Dependencies a package needs without importing them in Python.
NOT_IMPORTED = {'rosidl_default_runtime', 'ament_cmake', 'ament_cmake_python',
                'rosidl_default_generators', 'ament_lint_auto', 'ament_lint_common',
                'ament_copyright', 'ament_flake8', 'ament_pep257', 'launch_testing',
                'launch_testing_ros', 'ros2cli'}

PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'setup.py').is_file())


def launched(package: str, tmp: Path) -> set:
    """The packages whose executables ``package`` starts (cr_bringup: the whole graph, and a
    colony's).
    """
    if package != 'cr_bringup':
        return set()
    from cr_bringup.colony_graph import colony_nodes
    from cr_bringup.graph import graph_nodes
    return {s.package for s in (*graph_nodes(record=True, run_dir=tmp),
                                *colony_nodes(2, 0, 1, tmp))}


def imported(paths) -> set:
    """The rosdep keys of every module the Python files under ``paths`` import (not the tests'
    own tooling: the modules of every package's test folder).
    """
    keys = set()
    local = {f.stem for f in SRC.glob('*/test/*.py')}
    for root in paths:
        files = sorted(root.rglob('*.py')) if root.is_dir() else []
        for f in files:
            for node in ast.walk(ast.parse(f.read_text(), str(f))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split('.')[0]
                    if top not in sys.stdlib_module_names and top not in local:
                        keys.add(ROSDEP_KEYS.get(top, top))
    return keys


def declared(package: str) -> tuple[set, set]:
    """(run dependencies, test dependencies) of a package.xml."""
    root = ET.parse(SRC / package / 'package.xml').getroot()
    run = {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag)}
    test = {e.text.strip() for e in root.iter('test_depend')}
    return run, test


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_lists_exactly_what_the_package_imports(package, tmp_path):
    run, test = declared(package)
    code = (imported([SRC / package / package, SRC / package / 'launch'])
            | launched(package, tmp_path)) - {package}
    tests = imported([SRC / package / 'test']) - {package} - code
    assert code - run == set(), f'{package}: imported but not in package.xml'
    assert run - code - NOT_IMPORTED == set(), f'{package}: in package.xml, never imported'
    assert tests - test - run == set(), f'{package}: its tests import, no test_depend'
    assert test - tests - NOT_IMPORTED == set(), \
        f'{package}: test_depend that its tests never import (or already a run dependency)'

"""The workspace's one code-style configuration, as every package's lint tests use it.

Each package has ``test/test_flake8.py`` and ``test/test_pep257.py``, as ros2/examples has
them; both run the ament linters with ``share/cr_common/config/ament_flake8.ini``: ament's
default plus D205, D400 and D401 (why: docs/architecture.md, "Code style").
"""
import configparser
from pathlib import Path

from ament_index_python.packages import get_package_share_directory


def package_of(test_file: str) -> Path:
    """The package directory of a test file (``<package>/test/test_*.py``)."""
    return Path(test_file).resolve().parents[1]


def flake8_config() -> Path:
    """The installed ``ament_flake8.ini`` of the workspace."""
    return Path(get_package_share_directory('cr_common')) / 'config' / 'ament_flake8.ini'


def flake8_argv() -> list:
    """ament_flake8's arguments: the workspace's configuration over the working directory."""
    return ['--config', str(flake8_config()), '.']


def pep257_argv(package: Path) -> list:
    """ament_pep257's arguments: the docstring checks flake8 makes with the configuration.

    That is pydocstyle's pep257 convention (as flake8-docstrings uses it), less the D codes
    the configuration ignores; not ament's own convention, whose D213 and D415 contradict
    the one-line-first docstrings of the project.
    """
    config = configparser.ConfigParser()
    config.read(flake8_config())
    ignored = [code.strip() for code in config['flake8']['extend-ignore'].split(',')]
    return [str(package), '--convention', 'pep257',
            '--add-ignore', *[code for code in ignored if code.startswith('D')]]

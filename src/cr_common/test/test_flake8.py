"""flake8 over this package, with the workspace's configuration (cr_common's ament_flake8.ini)."""
from pathlib import Path

from ament_flake8.main import main_with_errors
from ament_index_python.packages import get_package_share_directory
import pytest

PACKAGE = Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    config = Path(get_package_share_directory('cr_common')) / 'config' / 'ament_flake8.ini'
    monkeypatch.chdir(PACKAGE)  # ament_flake8 looks for AMENT_IGNORE from the working dir
    rc, errors = main_with_errors(argv=['--config', str(config), '.'])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)

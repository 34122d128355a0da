"""pydocstyle over this package: the checks flake8 makes of docstrings with the workspace's
configuration (cr_common's ament_flake8.ini): the pep257 convention, less the codes it ignores.
"""
import configparser
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from ament_pep257.main import main
import pytest

PACKAGE = Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    config = configparser.ConfigParser()
    config.read(Path(get_package_share_directory('cr_common')) / 'config' / 'ament_flake8.ini')
    ignored = [code.strip() for code in config['flake8']['extend-ignore'].split(',')]
    rc = main(argv=[str(PACKAGE), '--convention', 'pep257',
                    '--add-ignore', *[code for code in ignored if code.startswith('D')]])
    assert rc == 0, 'Found code style errors / warnings'

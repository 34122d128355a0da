"""pydocstyle (PEP 257) over this package: ament's convention, less the codes the workspace's
flake8 configuration (cr_common's ament_flake8.ini) also ignores.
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
    rc = main(argv=[str(PACKAGE), '--add-ignore', *[c for c in ignored if c.startswith('D')]])
    assert rc == 0, 'Found code style errors / warnings'

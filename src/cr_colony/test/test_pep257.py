"""pydocstyle over this package: flake8's docstring checks (:func:`cr_common.lint.pep257_argv`)."""
from ament_pep257.main import main
from cr_common.lint import package_of, pep257_argv
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=pep257_argv(package_of(__file__)))
    assert rc == 0, 'Found code style errors / warnings'

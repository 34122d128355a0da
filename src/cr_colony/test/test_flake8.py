"""flake8 over this package, with the workspace's configuration (:mod:`cr_common.lint`)."""
from ament_flake8.main import main_with_errors
from cr_common.lint import flake8_argv, package_of
import pytest


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(package_of(__file__))  # ament_flake8 finds AMENT_IGNORE from here
    rc, errors = main_with_errors(argv=flake8_argv())
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)

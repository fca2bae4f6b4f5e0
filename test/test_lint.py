"""The code outside the packages (system tests, benchmarks, tools) follows the packages' style."""

import pathlib

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main

ROOT = pathlib.Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / name) for name in ('test', 'bench', 'tools')]


def test_flake8():
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, f'{len(errors)} code style errors:\n' + '\n'.join(errors)


def test_pep257():
    assert pep257_main(argv=PATHS) == 0, 'docstring style errors (see the captured output)'

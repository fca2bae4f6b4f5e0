"""The code outside the packages (system tests, benchmarks, tools) follows the packages' style."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / name) for name in ('test', 'bench', 'tools')]


def run_linter(module):
    # A process of its own: flake8 forks workers, and forking this process, whose earlier tests
    # left DDS threads behind, can crash the child.
    program = f'import sys; from {module} import main; sys.exit(main(sys.argv[1:]))'
    return subprocess.run([sys.executable, '-c', program, *PATHS], capture_output=True,
                          text=True, timeout=300)


def test_flake8():
    result = run_linter('ament_flake8.main')
    assert result.returncode == 0, result.stdout + result.stderr


def test_pep257():
    result = run_linter('ament_pep257.main')
    assert result.returncode == 0, result.stdout + result.stderr

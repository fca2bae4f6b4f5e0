"""
Point the ROS 2 wheels' CMake files at this venv's Python and numpy headers.

The wheels were built in a manylinux image and their installed CMake config files name that
image's paths (toolchain.md, quirk 2). Rewriting them is idempotent.
"""

import pathlib
import sys
import sysconfig

import numpy

BUILDER_PYTHON_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
BUILDER_NUMPY_INCLUDE = '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'


def main(venv):
    # numpy's path contains the Python prefix, so it is replaced first.
    replacements = [
        (BUILDER_NUMPY_INCLUDE, numpy.get_include()),
        (BUILDER_PYTHON_INCLUDE, sysconfig.get_paths()['include']),
    ]
    changed = 0
    for path in pathlib.Path(venv, 'share').rglob('*.cmake'):
        text = path.read_text()
        fixed = text
        for old, new in replacements:
            fixed = fixed.replace(old, new)
        if fixed != text:
            path.write_text(fixed)
            changed += 1
    print(f'vdi: fixed wheel build paths in {changed} file(s)')


if __name__ == '__main__':
    main(sys.argv[1])

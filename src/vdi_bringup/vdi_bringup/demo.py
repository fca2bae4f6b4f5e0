"""The demo tool (placeholder until its issue lands)."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog='demo', description='Placeholder: not implemented yet.')
    parser.parse_args(argv)
    print('demo: not implemented yet', file=sys.stderr)
    return 1

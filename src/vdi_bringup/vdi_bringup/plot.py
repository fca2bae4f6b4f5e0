"""The plot tool (placeholder until its issue lands)."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog='plot', description='Placeholder: not implemented yet.')
    parser.parse_args(argv)
    print('plot: not implemented yet', file=sys.stderr)
    return 1

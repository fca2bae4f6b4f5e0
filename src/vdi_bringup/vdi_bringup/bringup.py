"""The bringup tool (placeholder until its issue lands)."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog='bringup', description='Placeholder: not implemented yet.')
    parser.parse_args(argv)
    print('bringup: not implemented yet', file=sys.stderr)
    return 1

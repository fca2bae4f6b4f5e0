"""The echo tool (placeholder until its issue lands)."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog='echo', description='Placeholder: not implemented yet.')
    parser.parse_args(argv)
    print('echo: not implemented yet', file=sys.stderr)
    return 1

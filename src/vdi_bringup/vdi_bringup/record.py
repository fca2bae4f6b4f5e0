"""The record tool (placeholder until its issue lands)."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog='record', description='Placeholder: not implemented yet.')
    parser.parse_args(argv)
    print('record: not implemented yet', file=sys.stderr)
    return 1

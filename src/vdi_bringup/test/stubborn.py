"""Test program that ignores SIGINT and SIGTERM: only SIGKILL stops it."""

import signal
import time

if __name__ == '__main__':
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    print('stubborn: ignoring SIGINT and SIGTERM', flush=True)
    while True:
        time.sleep(1.0)

"""The ``jaxik`` console script. SIGINT and SIGTERM end the process quietly (130, 143) from
its first moment, while the command line itself is still being imported; ``cli.main`` then
replaces these handlers with its own, which also remove the temporary files of unfinished
writes. (The command line does not import this module: it is told which handlers to replace.)"""

import os
import signal
import sys


def early_exit(signum, frame):
    try:
        os.write(2, b"jaxik: interrupted\n" if signum == signal.SIGINT else b"jaxik: terminated\n")
    finally:
        os._exit(130 if signum == signal.SIGINT else 143)


def main():
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not if ignored (a background job)
        signal.signal(signal.SIGINT, early_exit)
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, early_exit)
    from .cli import main as cli_main

    sys.exit(cli_main(replaces=(early_exit,)))

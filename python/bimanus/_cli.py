"""The ``bimanus`` console command: the Rust CLI itself, run in this process."""

import signal
import sys

from . import _native


def main() -> None:
    """Runs ``bimanus`` with ``sys.argv`` and exits with its code. Ctrl-C and a closed pipe
    end the process as they end the Rust binary (Python's own handlers would only act once
    the Rust code returned)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    sys.exit(_native.cli_main(sys.argv))

"""``python -m mocap_clean``: the batch command (see :mod:`mocap_clean.cli`)."""

import signal
import sys

try:
    from . import cli

    code = cli.main()
except KeyboardInterrupt:  # before any take started, or once the run has said what it did
    started = sys.modules.get("mocap_clean.cli")
    if started is None or not started.STARTED:
        print("\ninterrupted: nothing was cleaned or written", file=sys.stderr)
    code = 130
finally:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # exiting: a late Ctrl-C changes nothing

raise SystemExit(code)

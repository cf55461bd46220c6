"""``python -m mocap_clean``: the batch command (see :mod:`mocap_clean.cli`)."""

import signal
import sys


def _before_the_run(signum, _frame):
    """SIGTERM or SIGHUP before any take started (the run installs its own handlers)."""
    print(f"\ninterrupted: nothing was cleaned or written ({signal.Signals(signum).name})",
          file=sys.stderr)  # fmt: skip
    raise SystemExit(128 + signum)


for _name in ("SIGTERM", "SIGHUP"):
    if hasattr(signal, _name):
        signal.signal(getattr(signal, _name), _before_the_run)

try:
    from . import cli

    code = cli.main()
except KeyboardInterrupt:  # before any take started, or once the run has said what it did
    started = sys.modules.get("mocap_clean.cli")
    if started is None or not started.STARTED:
        print("\ninterrupted: nothing was cleaned or written", file=sys.stderr)
    code = 130
finally:
    # exiting: a late signal changes nothing
    for _name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, _name):
            signal.signal(getattr(signal, _name), signal.SIG_IGN)

raise SystemExit(code)

"""``python -m mocap_clean``: the batch command (see :mod:`mocap_clean.cli`)."""

import contextlib
import os
import signal
import sys


def _before_the_run(signum, _frame):
    """SIGTERM or SIGHUP before any take started (the run installs its own handlers)."""
    print(f"\ninterrupted: nothing was cleaned or written ({signal.Signals(signum).name})",
          file=sys.stderr)  # fmt: skip
    raise SystemExit(128 + signum)


def _while_importing(signum, _frame):
    """Ctrl-C, SIGTERM or SIGHUP while the modules load: numpy turns an exception raised
    inside its import into an ImportError with two tracebacks (exit 1), so nothing is
    raised: nothing has been written yet, the process ends here."""
    with contextlib.suppress(OSError, ValueError):
        print("\ninterrupted: nothing was cleaned or written", file=sys.stderr, flush=True)
    os._exit(128 + signum)


# a signal ignored when the command starts stays ignored (nohup: SIGHUP; a background job
# of a script: SIGINT), the run's own handlers included
_SIGNALS = {
    _sig: signal.getsignal(_sig)
    for _sig in (getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))
    if signal.getsignal(_sig) != signal.SIG_IGN
}
for _sig in _SIGNALS:
    signal.signal(_sig, _while_importing)

try:
    from . import cli

    for _sig, _old in _SIGNALS.items():
        signal.signal(_sig, _old if _sig == signal.SIGINT else _before_the_run)
    code = cli.main()
except KeyboardInterrupt:  # before any take started, or once the run has said what it did
    started = sys.modules.get("mocap_clean.cli")
    if started is None or not started.STARTED:
        with contextlib.suppress(OSError, ValueError):  # standard error unwritable: lost
            print("\ninterrupted: nothing was cleaned or written", file=sys.stderr)
    code = 130
finally:
    # exiting: a late signal changes nothing
    for _name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, _name):
            signal.signal(getattr(signal, _name), signal.SIG_IGN)

raise SystemExit(code)

"""``python -m mocap_clean``: the batch command (see :mod:`mocap_clean.cli`)."""

from .cli import main

raise SystemExit(main())

"""``python -m rnmujoco``: the command line (:mod:`rnmujoco.cli`)."""

from rnmujoco.cli import main

raise SystemExit(main())

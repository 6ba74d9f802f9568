"""`python -m ovruf.cli`: the console script `ovruf`."""

from ovruf.cli import main

raise SystemExit(main())

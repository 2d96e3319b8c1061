"""``python -m milp_opacity`` is the CLI."""

from milp_opacity.cli import main

raise SystemExit(main())

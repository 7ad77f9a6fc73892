"""`python -m sensecpg_mj` is the `sensecpg` command."""

from sensecpg_mj.cli import main

raise SystemExit(main())

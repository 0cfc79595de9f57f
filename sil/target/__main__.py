"""``python -m ctrlgen.sil.target``: see :mod:`ctrlgen.sil.target.cli`."""

from ctrlgen.sil.target.cli import main

raise SystemExit(main())

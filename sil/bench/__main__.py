"""``python -m ctrlgen.sil.bench``: see :mod:`ctrlgen.sil.bench.cli`."""

from ctrlgen.sil.bench.cli import main

raise SystemExit(main())

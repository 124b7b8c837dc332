"""``python -m text2room ...``: the same as the ``text2room`` command."""

from .cli import main

raise SystemExit(main())

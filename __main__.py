"""Allow ``python -m auvdepth``."""
from .scripts.cli import main

raise SystemExit(main())

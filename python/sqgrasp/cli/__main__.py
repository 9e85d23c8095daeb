"""`python -m sqgrasp.cli`: the `sqgrasp` command."""

import sys

from . import main

sys.exit(main())

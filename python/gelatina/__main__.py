"""``python -m gelatina`` runs the command line."""

import sys

from gelatina.cli import main

sys.exit(main())

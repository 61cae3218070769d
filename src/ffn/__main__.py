"""``python -m ffn`` runs the ``ffn`` command."""

import sys

from ffn.cli import main

sys.exit(main())

"""``python -m formation_env.config [FILE...]``: print the schema reference or validate files."""

import sys

from formation_env.config.reference import main

raise SystemExit(main(sys.argv[1:]))

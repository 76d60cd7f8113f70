"""`python -m ssrl_ros ...` is the `ssrl` command."""

import sys

from .cli.main import main

sys.exit(main())

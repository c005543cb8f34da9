"""``python -m gripper_cvae VERB ...``: the ``gripper-cvae`` command, for subprocesses (the zoo, tests)."""

import sys

from .cli.main import main

sys.exit(main())

"""``python -m twin.cli``: as the ``twincell`` command."""

import sys

from twin.cli.launch import main

sys.exit(main())

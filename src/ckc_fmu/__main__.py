"""``python -m ckc_fmu``: the same as the ``ckc-fmu`` console script."""
import sys

from .cli import main

sys.exit(main())

"""`python -m memscosim identify ...`: the commands of memscosim.tool."""
import sys

from .tool import main

sys.exit(main())

import sys

from loadshare.commands.cli import main

sys.exit(main())

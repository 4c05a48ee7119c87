import sys

from groundstation.external.cli import main

sys.exit(main())

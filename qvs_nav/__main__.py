import sys

from qvs_nav.cli import main

sys.exit(main())

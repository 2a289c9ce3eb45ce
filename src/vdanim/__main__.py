import sys

from vdanim.cli import main

sys.exit(main())

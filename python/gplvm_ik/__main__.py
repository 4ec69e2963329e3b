import sys

from gplvm_ik.cli import main

sys.exit(main())

import sys

from dronecine.cli import main

sys.exit(main())

import sys

from geosense.cli import main

sys.exit(main())

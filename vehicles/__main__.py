import sys

from vehicles.process import main

sys.exit(main())

import sys

from hydro_rig_sim.cli import main

sys.exit(main())

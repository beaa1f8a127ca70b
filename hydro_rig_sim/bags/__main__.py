"""``python -m hydro_rig_sim.bags record|plot ...``: the ``hydro_rig`` command line."""

import sys

from hydro_rig_sim.cli import main

if __name__ == '__main__':
    sys.exit(main())

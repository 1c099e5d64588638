"""`python -m edge.train`: train the marker U-Net (options: `python -m edge.train --help`)."""

import sys

from edge.train.trainer import main

if __name__ == "__main__":
    sys.exit(main())

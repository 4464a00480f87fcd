import sys

from gpumorph.cli import main

sys.exit(main())

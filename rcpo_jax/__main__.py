import sys

from rcpo_jax.cli import main

sys.exit(main())

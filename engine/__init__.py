"""bindbot engine: the simulation (field, cues, robot, world, controller, experiments). Knows nothing of game or app."""

import numpy as np  # noqa: F401 - loaded first, so its BLAS can be limited below
from threadpoolctl import threadpool_limits

# The engine's matrix products are small (36 x 36, batches of at most a few thousand rows), and
# trials run in parallel processes: BLAS threads only add synchronisation, and on a busy 2-core
# machine they cut the batched field's speed by up to 4x. One BLAS thread per process.
threadpool_limits(limits=1, user_api="blas")

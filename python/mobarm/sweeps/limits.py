# SPDX-License-Identifier: BSD-3-Clause
"""The sweeps' limits, defaults, run status codes and their error."""
from __future__ import annotations

import re

from ..scenario import ScenarioError


# The client holds each axis's values and the status (1 byte per run); a run's coordinates and its
# scenario are worked out from its index when needed, so nothing else grows with the runs.
MAX_RUNS = 10**7
MAX_CHUNK_RUNS = 10**5
# Runs per task and per stored chunk, by default: each chunk costs about 2 ms per stored array to
# write (35 arrays with every signal), small against 32 runs, and little to lose to Ctrl-C; a small
# sweep is cut into at least 16 chunks so that its workers finish together.  The chunking is fixed
# by the sweep alone (not by the cluster), so any cluster can resume a store.
DEFAULT_CHUNK_RUNS = 32
MIN_CHUNKS = 16
DEFAULT_DECIMATION = 1000
DEFAULT_MAX_CHUNK_BYTES = 256 * 2**20
ERROR_CHARS = 240
# status: 0 = not computed (yet), 1 = ran, 2 = refused by the core (its error in `error`)
PENDING, OK, FAILED = 0, 1, 2
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mu", "sigma")}
KINDS = ("values", "grid", *DISTRIBUTIONS)
_AXIS_KEYS = {"field", "zip", *KINDS}
_SWEEP_KEYS = {"axes", "samples", "seed", "decimation", "signals", "chunk_runs", "engine", "scenario"}
_FIELD = re.compile(r"^([A-Za-z_][A-Za-z0-9_.]*)((?:\[[0-9]+\])*)$")
_STORE_ATTR = "mobarm_sweep"


class SweepError(ScenarioError):
    """A sweep definition, store or cluster that cannot be used; names the key and the value."""

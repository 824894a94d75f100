"""Twins (Bano et al., OPODIS 2021): the public names of its space, execution and shared execution, in one place.

- twins_space: the scenario space, one scenario per class (`TwinsSpace`: counting, enumeration,
  canonical forms, sampling, --restrict, shards);
- twins_run: the one driver step, and `execute`, the reference run of one scenario from scratch;
- twins_shared: `TwinsExecutor`, the same results while sharing work between scenarios (the
  question trie, remembered transitions), and the batches executors ship;
- twins_kernel: `KernelTwinsRunner`, the same results for the hotstuff rules from the handlers
  transcribed onto numbers (an accelerator held to the spec by tests and spot checks).
"""

from .twins_run import TwinsResult, execute
from .twins_shared import TwinsBatch, TwinsExecutor, batches, run_batch, shared_executor
from .twins_space import RESTRICTIONS, TwinsSpace, set_partitions

__all__ = ["RESTRICTIONS", "TwinsBatch", "TwinsExecutor", "TwinsResult", "TwinsSpace", "batches", "execute", "run_batch",
           "set_partitions", "shared_executor"]

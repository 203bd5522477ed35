"""mrs for Python: a scenario file of the mrs simulator as a PettingZoo ParallelEnv or a batched VecEnv.

    import mrs
    env = mrs.parallel_env("scenarios/scenario4.ron", seed=1)   # PettingZoo ParallelEnv, one environment
    venv = mrs.VecEnv("scenarios/scenario4.ron", num_envs=1024, seed=1)   # NumPy arrays [B, N, ...]

Everything is computed by the Rust library (the `mrs._mrs` extension): observations, rewards per term,
masks, outcomes, the scripted policies, pictures. docs/PYTHON.md describes the semantics.
"""

from ._mrs import ScenarioError
from .parallel import MrsParallelEnv, parallel_env
from .vec import Step, VecEnv

__all__ = ["MrsParallelEnv", "ScenarioError", "Step", "VecEnv", "parallel_env"]

"""examples/ppo_predators.py runs end to end on a tiny budget: it trains, and its evaluation counts
every round (the figures of a real run are in docs/PYTHON.md)."""

import importlib.util
import math

from conftest import ROOT


def test_ppo_example_trains_and_evaluates():
    spec = importlib.util.spec_from_file_location("ppo_predators", ROOT / "examples" / "ppo_predators.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    scenario = str(ROOT / "scenarios" / "scenario4.ron")
    argv = ["--scenario", scenario, "--num-envs", "8", "--num-steps", "16", "--total-steps", "512"]
    summary = example.main(argv + ["--eval-rounds", "12", "--update-epochs", "2", "--json"])
    assert summary["env_steps"] == 512 and summary["updates"] == 4
    for key in ("pg_loss", "v_loss", "entropy"):
        assert math.isfinite(summary[key]), key
    for side in ("eval", "eval_random_predators"):
        rates = summary[side]
        assert set(rates) == {"wins", "draws", "losses"}
        assert math.isclose(sum(rates.values()), 1.0), rates
        assert all(round(r * 12) == r * 12 or math.isclose(round(r * 12), r * 12) for r in rates.values())

"""save_module refuses what load_champion would refuse: a champion file is never written unreadable."""

from __future__ import annotations

import pytest
import torch

from prosky.sim import presets
from prosky.train.champion import champion_meta, load_champion, save_module


def _meta():
    return champion_meta(presets.reference_code())


def test_a_good_champion_round_trips(tmp_path):
    path = save_module(torch.nn.Linear(11, 32), tmp_path / "champion.pt", _meta())
    module, meta = load_champion(path)
    assert meta == _meta() and module(torch.zeros(3, 11)).shape == (3, 32)
    # a float64 module is probed in float64 (a float32 probe would fail its matmul)
    path = save_module(torch.nn.Linear(11, 32).double(), tmp_path / "champion64.pt", _meta())
    module, _ = load_champion(path)
    assert module(torch.zeros(1, 11, dtype=torch.float64)).dtype == torch.float64


def _damaged(meta: dict, how: str) -> dict:
    if how == "format":
        del meta["format"]
    elif how == "dim":
        meta["observation"]["dim"] = 17
    elif how == "actions":
        del meta["actions"]["n_actions"]
    elif how == "scenario":
        meta["scenario"]["num_steps"] = -1
    elif how == "json":
        meta["extra"] = {1, 2}  # a set: not JSON
    return meta


@pytest.mark.parametrize("how, flaw", [
    ("format", "no 'format'"),
    ("dim", "contradicts itself: its scenario has dim 11"),
    ("actions", "lacks 'actions' with 'n_actions'"),
    ("scenario", "unreadable scenario"),
    ("json", "not JSON-serialisable"),
])
def test_a_flawed_meta_is_refused_before_anything_is_written(tmp_path, how, flaw):
    with pytest.raises(ValueError, match="^meta: ") as e:
        save_module(torch.nn.Linear(11, 32), tmp_path / "champion.pt", _damaged(_meta(), how))
    assert flaw in str(e.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("module, flaw", [
    (torch.nn.Linear(11, 4), "returns a torch.float32 tensor of shape [1, 4] for an observation of shape "
                             "[1, 11]; a champion returns float scores of shape [1, 32]"),  # another config
    (torch.nn.Linear(12, 32), "fails on an observation of shape [1, 11]"),
])
def test_a_module_that_does_not_fit_the_meta_is_refused(tmp_path, module, flaw):
    with pytest.raises(ValueError, match="^module: ") as e:
        save_module(module, tmp_path / "champion.pt", _meta())
    assert flaw in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_a_module_whose_scores_overflow_on_the_first_observation_is_refused(tmp_path):
    """Finite at a zero observation, infinite at the scenario's first one (as huge weights give): the
    file `evaluate model` would refuse is not written."""
    module = torch.nn.Linear(11, 32, bias=False)
    torch.nn.init.constant_(module.weight, 3e38)
    assert torch.isfinite(module(torch.zeros(1, 11))).all()
    with pytest.raises(ValueError, match=r"^module: returns non-finite scores for an observation of shape "
                                         r"\[1, 11\]"):
        save_module(module, tmp_path / "champion.pt", _meta())
    assert list(tmp_path.iterdir()) == []
    # finite in float64, infinite in float32, as `evaluate model` runs a champion
    module = torch.nn.Linear(11, 32, bias=False).double()
    torch.nn.init.constant_(module.weight, 1e300)
    with pytest.raises(ValueError, match=r"^module: returns non-finite scores .* in float32, as prosky "
                                         r"evaluate model runs it"):
        save_module(module, tmp_path / "champion.pt", _meta())
    assert list(tmp_path.iterdir()) == [] and module.weight.dtype == torch.float64  # the module unchanged


def test_another_preset_gets_the_inputs_the_champion_trained_on():
    """with_champion_inputs keeps the layout, and picks the obs_state that shows the same state (before or
    after each move) under the target's timing; a target that cannot show it is a ScenarioMismatch."""
    from prosky.train.evaluate import ScenarioMismatch, with_champion_inputs

    published = presets.reference_code()  # pre_move, rates: the state before each move
    assert published.observes_before_move and not presets.paper().observes_before_move
    same = with_champion_inputs(presets.reference_code(power_dbm=30.0), published)
    assert (same.observation, same.obs_state, same.power_dbm) == ("reference_code", "rates", 30.0)
    with pytest.raises(ScenarioMismatch, match="trained on the state before it"):
        with_champion_inputs(presets.paper(), published)
    # the state after each move: 'current' under pre_move, 'rates' (the same state) under post_move
    after = with_champion_inputs(presets.paper(), published.replace(obs_state="current"))
    assert (after.observation, after.obs_state, after.timing) == ("reference_code", "current", "post_move")
    assert not after.observes_before_move
    back = with_champion_inputs(presets.reference_code(), presets.paper())
    assert (back.observation, back.obs_state, back.timing) == ("paper", "current", "pre_move")
    assert not back.observes_before_move


def test_evaluate_champion_takes_a_scenario_with_the_champions_inputs(tmp_path):
    """A Scenario given as `scenario` is run with the inputs the champion trained on (here the state
    after each move), as the function form with `with_champion_inputs` does; anything else that is not a
    function is refused, naming the argument."""
    from prosky.train.evaluate import evaluate_champion, with_champion_inputs

    torch.manual_seed(0)
    trained = presets.reference_code(obs_state="current")
    path = save_module(torch.nn.Linear(11, 32), tmp_path / "champion.pt", champion_meta(trained))
    target = presets.reference_code(rmin=2.0)
    given = evaluate_champion(path, target)
    assert given["obs_state"] == "current" and given["rmin"] == 2.0
    assert given == evaluate_champion(path, lambda stored: with_champion_inputs(target, stored))
    assert given["sum_rate_gbps"] != evaluate_champion(path, lambda stored: target)["sum_rate_gbps"]
    with pytest.raises(TypeError, match=r"^scenario: expected a Scenario or a function of the stored one"):
        evaluate_champion(path, "reference_code")

"""Run a saved champion for one episode and report the DESIGN.md metrics."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

import torch

from ..atomic import write_text_atomic
from ..baselines.oracle import fraction_of_bound
from ..errors import DISK_FAILURES, ArgumentError, StdoutError
from ..sim import Scenario, UavNomaEnv, rollout
from ..sim.observation import obs_dim
from .champion import load_champion, scores_flaw


class ScenarioMismatch(ValueError):
    """The chosen scenario's observation or action count differs from the champion's, or its timing
    cannot show the state the champion's inputs showed in training."""


def with_champion_inputs(target: Scenario, stored: Scenario) -> Scenario:
    """`target` (another preset to run a champion on) with the inputs the champion trained on in
    `stored`: its observation layout, and the obs_state under which `target`'s observation shows the same
    state, the one before each move or the one after it (the same name means another state under another
    timing). A ScenarioMismatch where `target`'s timing cannot show the state before each move, which a
    champion of the published code's observation saw."""
    if target.timing == stored.timing:
        obs_state = stored.obs_state
    elif stored.observes_before_move:
        raise ScenarioMismatch(
            f"scenario {target.name!r} has timing {target.timing!r}: its observations show the state after "
            "each move, but the champion was trained on the state before it (timing 'pre_move', obs_state "
            "'rates')")
    else:
        obs_state = "current"  # the state after the move, under either timing
    return target.replace(observation=stored.observation, obs_state=obs_state)


class NonFiniteScores(ValueError):
    """A champion's module returned a non-finite score during its episode (its argmax would be no choice)."""


def champion_policy(module: torch.nn.Module, check_finite: bool = False):
    """policy(obs, t) -> argmax action of a module mapping obs [B, obs_dim] to scores [B, n_actions].
    With `check_finite`, a NonFiniteScores naming the step where some score is inf or NaN."""

    def policy(obs: torch.Tensor, t: int) -> torch.Tensor:
        scores = module(obs)
        if check_finite and not bool(torch.isfinite(scores).all()):
            raise NonFiniteScores(f"returns non-finite scores at step {t} of its episode (0 is the first)")
        return scores.argmax(dim=-1)

    return policy


def _check_scores(module: torch.nn.Module, env: UavNomaEnv, path: str | Path) -> None:
    """An ArgumentError naming the champion unless its module maps the first observation [1, obs_dim] to
    finite float scores [1, n_actions] (`scores_flaw`)."""
    rng = env.generator.get_state()  # the probe's reset draws no numbers the episode then misses
    obs, _ = env.reset()
    env.generator.set_state(rng)
    flaw, cause = scores_flaw(module, obs, env.num_actions)
    if flaw:
        raise ArgumentError(f"champion: {path}'s module {flaw}") from cause


def _is_stdout(path: str | Path) -> bool:
    """Whether `path` is the file or pipe this process's stdout writes to (a file written there by name
    would overwrite what stdout writes, or be overwritten by it)."""
    try:
        return os.path.samestat(os.stat(path), os.fstat(sys.stdout.fileno()))
    except (OSError, ValueError, AttributeError):  # no such file; a stdout that is closed or no file
        return False


def evaluate_champion(path: str | Path, scenario: Callable[[Scenario], Scenario] | Scenario | None = None,
                      device: torch.device | str = "cpu", trace: str | Path | None = None) -> dict:
    """One greedy episode of the champion at `path`; `scenario(stored)` may replace its stored scenario
    (another preset, other power or rmin), or `scenario` a Scenario to run it on instead, with the
    inputs the champion was trained on (`with_champion_inputs`); returns sum rate, SE, EE, per-user
    rates and env_steps."""
    if isinstance(scenario, Scenario):
        target = scenario
        scenario = lambda stored: with_champion_inputs(target, stored)  # noqa: E731
    elif scenario is not None and not callable(scenario):
        raise TypeError(f"scenario: expected a Scenario or a function of the stored one (such as lambda s: "
                        f"s.replace(rmin=2.0)), got {type(scenario).__name__}")
    module, meta = load_champion(path, map_location=str(device))
    stored = Scenario.from_dict(meta["scenario"])
    scn = scenario(stored) if scenario else stored
    if obs_dim(scn) != meta["observation"]["dim"] or scn.num_actions != meta["actions"]["n_actions"]:
        raise ScenarioMismatch(
            f"scenario {scn.name!r} has obs_dim {obs_dim(scn)} / {scn.num_actions} actions but the champion "
            f"expects {meta['observation']['dim']} / {meta['actions']['n_actions']}")
    module = module.to(dtype=torch.float32)
    env = UavNomaEnv(scn, num_envs=1, device=device, dtype=torch.float32, seed=0)
    with torch.no_grad():
        _check_scores(module, env, path)
        try:
            res = rollout(env, champion_policy(module, check_finite=True), record=trace is not None)
        except NonFiniteScores as e:
            raise ArgumentError(f"champion: {path}'s module {e}") from None
    out = res.summary(0)
    out.update({"scenario": scn.name, "power_dbm": scn.power_dbm, "rmin": scn.rmin,
                "reward": scn.reward_settings, "observation": scn.observation, "obs_state": scn.obs_state,
                "env_steps": scn.num_steps, "champion": str(path),
                "fraction_of_bound": fraction_of_bound(scn, out["sum_rate_gbps"])})
    if trace is not None:
        data = {**out, "scenario": scn.to_dict(), "actions": res.actions[:, 0].tolist(),
                "se": res.se_trace[:, 0].tolist()}
        text = json.dumps(data) + "\n"
        if _is_stdout(trace):  # (--trace /dev/stdout, or the file stdout goes to): in order, on stdout
            try:
                sys.stdout.write(text)
                sys.stdout.flush()
            except OSError as e:  # stdout's failure, as the result's own would be
                raise StdoutError(e.errno, e.strerror) from e
        else:
            _write_trace(trace, text)
        out["trace"] = str(trace)
    return out


def _write_trace(trace: str | Path, text: str) -> None:
    """Write the trace's file; an ArgumentError naming it where its name is at fault."""
    try:
        write_text_atomic(trace, text)
    except OSError as e:  # a folder that takes no files (/proc), a name too long, ...
        if e.errno in DISK_FAILURES:  # the disk's failure, not the argument's
            raise
        raise ArgumentError(f"trace: cannot write {trace} ({e.strerror or e})") from e

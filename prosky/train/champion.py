"""Champions as TorchScript files with their scenario and observation spec, and a topology picture."""

from __future__ import annotations

import copy
import json
import warnings
from pathlib import Path

import torch

from ..atomic import write_atomic
from ..devices import checked_device
from ..errors import ArgumentError, MissingFileError
from ..sim import Scenario, UavNomaEnv
from ..sim.actions import action_table
from ..sim.observation import describe, obs_dim

META_FILE = "prosky.json"


def champion_meta(scenario: Scenario, **extra) -> dict:
    """What a champion file stores beside the network: scenario, observation spec, action table."""
    return {
        "format": "prosky-champion/1",
        "scenario": scenario.to_dict(),
        "observation": {"layout": scenario.observation, "dim": obs_dim(scenario),
                        "names": describe(scenario), "state": scenario.obs_state},
        "actions": {
            "n_actions": scenario.num_actions,
            "columns": ["dx", "dy", "dh"] + [f"dshare{k}" for k in range(scenario.num_pairs)],
            "table": action_table(scenario.num_pairs, torch.int64).tolist(),
            "policy": "argmax of the module's output scores",
        },
        **extra,
    }


def save_module(module: torch.nn.Module, path: str | Path, meta: dict) -> Path:
    """Script `module` (obs [B, obs_dim] -> scores [B, n_actions]) and save it with `prosky.json`.

    A ValueError naming `meta` or `module`, with nothing written, unless `load_champion` and
    `prosky evaluate model` could read the file back: meta as `champion_meta` makes it, and the module
    mapping a zero observation and the scenario's first one, [1, obs_dim] each (on its device, in its float
    dtype and in float32), to finite float scores [1, n_actions] (a genome compiled with another config
    than the meta's scenario sizes would pick from the wrong actions; `evaluate model` runs it in float32
    and checks the first observation)."""
    try:
        blob = json.dumps(meta, indent=1)
    except (TypeError, ValueError) as e:
        raise ValueError(f"meta: not JSON-serialisable ({e})") from e
    flaw = meta_flaw(meta)
    if flaw:
        raise ValueError(f"meta: {flaw}")
    with warnings.catch_warnings():  # TorchScript is deprecated upstream but is the portable format asked for
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = module if isinstance(module, torch.jit.ScriptModule) else torch.jit.script(module)
    tensors = [*scripted.parameters(), *scripted.buffers()]
    like = {"device": tensors[0].device, "dtype": next((t.dtype for t in tensors if t.is_floating_point()),
                                                       torch.float32)} if tensors else {}
    first, _ = UavNomaEnv(Scenario.from_dict(meta["scenario"]), num_envs=1, seed=0).reset()
    runs = [(scripted, like)]  # on the module's device, in its float dtype (as torch.jit.load gives it)
    if like and like["dtype"] != torch.float32:  # and in float32, as `prosky evaluate model` runs it
        with warnings.catch_warnings():  # (casting a ScriptModule's copy reads its parameters' .grad)
            warnings.filterwarnings("ignore", message="The .grad attribute of a Tensor that is not a leaf")
            runs.append((copy.deepcopy(scripted).to(dtype=torch.float32), {**like, "dtype": torch.float32}))
    for module_as, on in runs:
        for obs in (torch.zeros(1, meta["observation"]["dim"]), first):
            with torch.no_grad():
                flaw, cause = scores_flaw(module_as, obs.to(**on), meta["actions"]["n_actions"])
            if flaw:
                how = "" if module_as is scripted else " in float32, as prosky evaluate model runs it"
                raise ValueError(f"module: {flaw}{how}") from cause

    def write(p: Path) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            torch.jit.save(scripted, str(p), _extra_files={META_FILE: blob})

    return write_atomic(path, write, keep_name=True)  # the archive's root folder takes the file's name


def scores_flaw(module, obs: torch.Tensor, n_actions: int) -> tuple[str | None, Exception | None]:
    """(None, None) if `module` maps `obs` [1, obs_dim] to finite float scores [1, n_actions], else
    (what is wrong, the exception it raised if any): a damaged or foreign module would crash an episode,
    or pick from the wrong number of actions without a word."""
    try:
        scores = module(obs)
    except Exception as e:  # whatever the foreign module raises
        cause = str(e).strip().splitlines()[-1] if str(e).strip() else ""  # TorchScript's ends with it
        if not cause.startswith(e.__class__.__name__):
            cause = f"{e.__class__.__name__}: {cause}"
        return f"fails on an observation of shape {list(obs.shape)} ({cause})", e
    want = [1, n_actions]
    if not isinstance(scores, torch.Tensor) or not scores.is_floating_point() or list(scores.shape) != want:
        got = (f"a {scores.dtype} tensor of shape {list(scores.shape)}" if isinstance(scores, torch.Tensor)
               else f"a {type(scores).__name__}")
        return (f"returns {got} for an observation of shape {list(obs.shape)}; a champion returns float "
                f"scores of shape {want}"), None
    if not bool(torch.isfinite(scores).all()):
        return f"returns non-finite scores for an observation of shape {list(obs.shape)}", None
    return None, None


def load_champion(path: str | Path, map_location: str = "cpu") -> tuple[torch.jit.ScriptModule, dict]:
    """Load a champion file: (module, metadata); an ArgumentError (MissingFileError) naming the file and
    the flaw if it is not one."""
    path = Path(path)
    checked_device(map_location)  # a bad device is not the file's fault
    if not path.is_file():
        raise MissingFileError(f"champion: no file at {path}")
    extra = {META_FILE: ""}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            module = torch.jit.load(str(path), map_location=map_location, _extra_files=extra)
    except RuntimeError as e:
        raise ArgumentError(f"champion: {path} is not a TorchScript file ({e.__class__.__name__})") from e
    if not extra[META_FILE]:
        raise ArgumentError(f"champion: {path} has no {META_FILE}; not a prosky champion")
    return module, _check_meta(extra[META_FILE], path)


def _check_meta(text: str, path: Path) -> dict:
    """The champion's parsed `prosky.json`; an ArgumentError naming the file and the flaw if it is damaged."""
    where = f"champion: {path}'s {META_FILE}"
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as e:
        raise ArgumentError(f"{where} is not valid JSON ({e})") from e
    flaw = meta_flaw(meta)
    if flaw:
        raise ArgumentError(f"{where} {flaw}")
    return meta


def meta_flaw(meta) -> str | None:
    """None if `meta` is a champion's metadata as `champion_meta` makes it, else what is wrong with it."""
    if not isinstance(meta, dict) or not str(meta.get("format", "")).startswith("prosky-champion/"):
        return "has no 'format': 'prosky-champion/...' entry; not a prosky champion"
    for key, sub in (("scenario", None), ("observation", "dim"), ("actions", "n_actions")):
        if not isinstance(meta.get(key), dict) or (sub and sub not in meta[key]):
            return f"lacks {key!r}" + (f" with {sub!r}" if sub else "")
    try:
        scenario = Scenario.from_dict(meta["scenario"])
    except (TypeError, ValueError) as e:
        return f"holds an unreadable scenario ({e})"
    own = {"observation": ("dim", obs_dim(scenario)), "actions": ("n_actions", scenario.num_actions)}
    for key, (sub, value) in own.items():
        if meta[key][sub] != value or isinstance(meta[key][sub], bool):
            return f"contradicts itself: its scenario has {sub} {value}, its {key!r} says {meta[key][sub]!r}"
    return None


def topology_layout(genome, config):
    """(networkx DiGraph of the enabled connections with their weights, {node: (x, y)}): inputs in
    column 0, outputs in the last, every other node in the column of its topological generation."""
    import networkx as nx

    g = nx.DiGraph()
    ins, outs = list(config.genome.input_keys), list(config.genome.output_keys)
    g.add_nodes_from(ins + outs)
    for (a, b), c in genome.connections.items():
        if c.enabled:
            g.add_edge(a, b, weight=c.weight)
    depth = {}
    for layer, nodes in enumerate(nx.topological_generations(g)):
        for n in nodes:
            depth[n] = layer
    last = max(depth.values(), default=1) + 1
    for n in outs:
        depth[n] = last
    for n in ins:
        depth[n] = 0
    pos = {}
    for layer in range(last + 1):
        col = sorted(n for n in g.nodes if depth.get(n, 1) == layer)
        for i, n in enumerate(col):
            pos[n] = (layer, -(i - (len(col) - 1) / 2))
    return g, pos


def draw_topology(genome, config, path: str | Path, title: str = "",
                  input_names: list[str] | None = None) -> Path:
    """PNG of the genome's enabled network: inputs left (named by `input_names`), outputs (action
    indices) right, hidden nodes by depth; blue edges positive, red negative, width ~ |weight|. Every
    edge runs left to right, from source to target, so none carries an arrowhead (matplotlib's arrow
    patches took 2.2 s for a 349-connection champion here, plain lines 0.3 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import networkx as nx

    g, pos = topology_layout(genome, config)
    ins, outs = list(config.genome.input_keys), list(config.genome.output_keys)
    colors = ["#6baed6" if n in ins else "#fd8d3c" if n in outs else "#74c476" for n in g.nodes]
    widths = [0.3 + min(abs(d["weight"]), 3.0) for _, _, d in g.edges(data=True)]
    edge_colors = ["#2c7fb8" if d["weight"] >= 0 else "#de2d26" for _, _, d in g.edges(data=True)]
    fig, ax = plt.subplots(figsize=(8, max(4, 0.25 * len(outs))))
    labels = {n: str(n) for n in g.nodes}
    if input_names is not None:
        labels.update({k: name for k, name in zip(ins, input_names, strict=True)})
    nx.draw_networkx(g, pos, ax=ax, labels=labels, node_color=colors, node_size=120, font_size=5,
                     width=widths, edge_color=edge_colors, arrows=False)
    ax.set_title(title or f"champion: {len(genome.nodes)} nodes, {g.number_of_edges()} enabled connections")
    ax.axis("off")

    def write(p: Path) -> None:
        fig.savefig(p, dpi=130, format="png", bbox_inches="tight")

    try:
        return write_atomic(path, write)
    finally:
        plt.close(fig)

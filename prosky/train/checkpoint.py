"""Training checkpoints on disk: reading one back and checking that it holds what `NeatTrainer.save`
writes (the fields, their types and sizes), with an ArgumentError naming the file and the flaw."""

from __future__ import annotations

import pickle
from pathlib import Path

import torch

from ..errors import DISK_FAILURES, ArgumentError, MissingFileError

#: Bytes of a generator's state by device type: a CPU Mersenne Twister's, a CUDA Philox generator's.
RNG_STATE_BYTES = {"cpu": len(torch.Generator().get_state()), "cuda": 16}


def checkpoint_device(state: dict) -> str:
    """The device type ('cpu', 'cuda') a checkpoint's run evaluated on; for checkpoints written before it
    was recorded, told by the env generator's state (a CPU generator's is thousands of bytes, a CUDA
    generator's 16)."""
    if state.get("device") is not None:
        return str(state["device"])
    return "cpu" if len(state["env_rng"]) == RNG_STATE_BYTES["cpu"] else "cuda"


CHECKPOINT_KEYS = ("scenario", "seeds", "envs_per_genome", "env_steps", "history", "env_rng", "populations")


def read_checkpoint(path: str | Path) -> dict:
    """The state a `NeatTrainer.save` wrote to `path`; an ArgumentError (MissingFileError) naming the
    file and the flaw otherwise. A checkpoint is a pickle: load only files you trust."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"--resume: no checkpoint at {path}")
    try:
        raw = path.read_bytes()
    except OSError as e:
        if e.errno in DISK_FAILURES:  # the disk's failure, not the argument's
            raise
        raise ArgumentError(f"--resume: cannot read {path} ({e.strerror or e})") from e
    try:
        state = pickle.loads(raw)
    except Exception as e:  # no pickle, a cut or damaged one, or one of classes this prosky cannot rebuild
        raise ArgumentError(f"--resume: {path} is not a readable checkpoint ({e.__class__.__name__}: "
                            f"{str(e):.100})") from e
    return checked_state(state, str(path))


def checked_state(state: object, source: str) -> dict:
    """``state`` where it holds every field `NeatTrainer.save` writes, of the type and size it writes;
    an ArgumentError naming ``source`` (the file, or "the state given") and the flaw otherwise."""
    if not isinstance(state, dict) or "populations" not in state:
        raise ArgumentError(f"--resume: {source} is not a prosky training checkpoint")
    missing = [k for k in CHECKPOINT_KEYS if k not in state]
    if missing or not isinstance(state["populations"], list) or not state["populations"]:
        raise ArgumentError(f"--resume: {source} is a damaged checkpoint ("
                            + (f"no {', '.join(missing)}" if missing else "no populations") + ")")
    flawed = _flawed_fields(state)
    if flawed:
        raise ArgumentError(f"--resume: {source} is a damaged checkpoint ({'; '.join(flawed)})")
    return state


def _flawed_fields(state: dict) -> list[str]:
    """The checkpoint fields whose type or size `NeatTrainer.save` never writes."""
    def count(v) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 0

    seeds, rng = state["seeds"], state["env_rng"]
    checks = {
        "seeds": isinstance(seeds, list) and bool(seeds) and all(count(s) for s in seeds),
        "populations": isinstance(seeds, list) and len(state["populations"]) == len(seeds),
        "envs_per_genome": count(state["envs_per_genome"]) and state["envs_per_genome"] >= 1,
        "env_steps": count(state["env_steps"]),
        "history": isinstance(state["history"], list),
        "env_rng": isinstance(rng, torch.Tensor) and rng.dtype == torch.uint8 and rng.dim() == 1
        and len(rng) in RNG_STATE_BYTES.values(),
        "compile": state.get("compile") in (None, True, False),
        "device": state.get("device") in (None, "cpu", "cuda"),
        "extinct": _extinct_ok(state),
    }
    return [f"{k}: {state.get(k)!r:.40}" for k, ok in checks.items() if not ok]


def _extinct_ok(state: dict) -> bool:
    """The extinct populations as `save` writes them: index -> reason, each with its last generation
    (genomes, (nodes, connections) per genome, species count) of pop_size genomes, and not every
    population extinct. (Checkpoints of 81999c7, whose kept generations had no species count, are
    refused.)"""
    extinct, frozen, pops = state.get("extinct", {}), state.get("frozen", {}), state["populations"]
    if not (isinstance(extinct, dict) and isinstance(frozen, dict) and set(extinct) == set(frozen)
            and len(extinct) < len(pops)):
        return False
    size = getattr(getattr(getattr(pops[0], "config", None), "neat", None), "pop_size", None)
    return all(type(k) is int and 0 <= k < len(pops) and isinstance(extinct[k], str)
               and isinstance(frozen[k], tuple) and len(frozen[k]) == 3 and _sized(frozen[k][0], size)
               and isinstance(frozen[k][1], tuple) and len(frozen[k][1]) == 2
               and all(_sized(v, size) for v in frozen[k][1])
               and type(frozen[k][2]) is int and frozen[k][2] >= 0 for k in extinct)


def _sized(v, n) -> bool:
    return hasattr(v, "__len__") and len(v) == n

"""End-to-end runs of every `prosky` subcommand, through a subprocess like a user's shell."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def prosky(*args: str, cwd: Path | None = None, check: bool = True) -> subprocess.CompletedProcess:
    """Run `python -m prosky.cli ARGS` and return the finished process."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    p = subprocess.run([sys.executable, "-m", "prosky.cli", *args], capture_output=True, text=True,
                       cwd=cwd or REPO, env=env, timeout=600)
    if check and p.returncode != 0:
        raise AssertionError(f"prosky {' '.join(args)} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")
    return p


def last_json(p: subprocess.CompletedProcess | str) -> dict:
    """The JSON object on the last line of a finished process's stdout (or of a captured stdout)."""
    return json.loads((p if isinstance(p, str) else p.stdout).strip().splitlines()[-1])


@pytest.mark.parametrize("r, published", [(0.0, 23.08), (1.0, 22.58), (2.5, 20.22)])
def test_evaluate_soa_published_row(r, published):
    out = last_json(prosky("evaluate", "soa", "--scenario", "reference_code", "--rmin", str(r), "--json"))
    assert round(out["sum_rate_gbps"], 2) == published
    for key in ("se_bps_hz", "ee_gbit_per_joule", "rates", "wall_s", "mean_reward", "steps_meeting_rmin"):
        assert key in out
    assert out["reward"] == {"kind": "reference_code", "w_r": 10.0, "w_s": 100.0, "w_u": 1.0}


def test_evaluate_oracle_keys_and_order():
    out = last_json(prosky("evaluate", "oracle", "--scenario", "reference_code", "--json"))
    for key in ("static_optimum_gbps", "episode_upper_bound_gbps", "position", "alpha", "sum_rate_gbps"):
        assert key in out, key
    assert out["reward"] == {"kind": "reference_code", "w_r": 10.0, "w_s": 100.0, "w_u": 1.0}
    soa = last_json(prosky("evaluate", "soa", "--scenario", "reference_code", "--json"))
    assert soa["sum_rate_gbps"] <= out["episode_upper_bound_gbps"] <= out["static_optimum_gbps"] + 1e-9


def test_evaluate_oracle_infeasible_is_reported():
    out = last_json(prosky("evaluate", "oracle", "--scenario", "reference_code", "--rmin", "40", "--json"))
    assert out["feasible"] is False
    assert out["static_optimum_gbps"] is None


@pytest.mark.parametrize("args, names", [
    (("evaluate", "soa", "--scenario", "nowhere"), "--scenario"),
    (("evaluate", "soa", "--rmin", "-1"), "--rmin"),
    (("evaluate", "soa", "--power-dbm", "nan"), "--power-dbm"),
    (("evaluate", "oracle", "--power-dbm", "inf"), "--power-dbm"),
    (("evaluate", "soa", "--num-users", "0", "--scenario", "random_layout"), "--num-users"),
    (("train", "neat", "--generations", "-3"), "--generations"),
    (("train", "neat", "--pop-size", "0"), "--pop-size"),
    (("evaluate", "model", "does-not-exist.pt"), "champion"),
    (("train", "neat", "--config", "no-such.ini", "--generations", "1"), "--config"),
    (("train", "neat", "--generations", "0"), "--generations"),
    (("evaluate", "soa", "--power-dbm", "300"), "--power-dbm"),
    (("evaluate", "soa", "--device", "cuda:0"), "--device"),
    (("bench", "--steps", "1"), "--steps"),
    (("train", "neat", "--resume", "no-such.pkl", "--generations", "2"), "--resume"),
    (("train", "neat", "--processes", "0"), "--processes"),
    (("train", "neat", "--processes", "2", "--compile", "off", "--generations", "2"), "--processes"),
])
def test_bad_arguments_exit_2_and_name_the_argument(args, names, tmp_path):
    if "cuda:0" in args:
        pytest.importorskip("torch")
        import torch

        if torch.cuda.is_available():
            pytest.skip("this machine has CUDA")
    p = prosky(*args, "--json", check=False, cwd=tmp_path)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert f"error: argument {names}" in p.stderr, p.stderr
    assert p.stdout == ""
    assert not list(tmp_path.rglob("*")), "a failed command left files behind"


def run_main(argv: list[str], capsys) -> tuple[int, str, str]:
    """`prosky.cli.main(argv)` in this process (faster than a subprocess): (exit status, stdout, stderr)."""
    from prosky.cli import main

    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("args, names", [
    (("evaluate", "soa", "--device", "meta"), "--device"),
    (("train", "neat", "--device", "meta", "--generations", "1"), "--device"),
    (("train", "neat", "--pop-size", "1", "--generations", "1"), "--pop-size"),
    (("train", "neat", "--seed", "-1", "--generations", "1"), "--seed"),
    (("train", "neat", "--seed", str(2**64), "--generations", "1"), "--seed"),
    (("train", "neat", "--seed", "5", "--seeds", str(2**63 - 1), "--generations", "1"), "--seeds"),
    (("evaluate", "soa", "--layout-seed", "3"), "--layout-seed"),
    (("train", "neat", "--layout-seed", "3", "--generations", "1"), "--layout-seed"),
    (("evaluate", "soa", "--scenario", "nowhere", "--num-users", "3"), "--scenario"),
    (("evaluate", "oracle", "--scenario", "random_layout", "--num-users", "17"), "--num-users"),
    (("train", "neat", "--logdir", "/proc/prosky-test/run", "--generations", "1", "--pop-size", "4"),
     "--logdir"),
    (("train", "neat", "--random-layouts", "--layout-seed", str(2**63), "--generations", "1"),
     "--layout-seed"),
    (("evaluate", "soa", "--scenario", "random_layout", "--layout-seed", "-5"), "--layout-seed"),
    (("evaluate", "soa", "--threads", "100000"), "--threads"),
    (("bench", "--threads", "100000"), "--threads"),
    (("evaluate", "soa", "--reward", "sum"), "--reward"),
    (("evaluate", "oracle", "--w-u", "nan"), "--w-u"),
    (("train", "neat", "--w-r", "inf", "--generations", "1"), "--w-r"),
    (("evaluate", "soa", "--w-s", "x"), "--w-s"),
    (("evaluate", "soa", "--w-s=-1"), "--w-s"),
    (("train", "neat", "--w-r", "1e38", "--generations", "1"), "--w-r"),
    (("evaluate", "oracle", "--w-u=-0.5", "--reward", "paper"), "--w-u"),
    # counts past 64 bits, which torch and numpy sizes cannot hold
    (("bench", "--steps", str(2**64)), "--steps"),
    (("bench", "--num-envs", "50", str(2**64)), "--num-envs"),
    (("train", "neat", "--pop-size", str(2**64), "--generations", "1"), "--pop-size"),
    (("train", "neat", "--envs-per-genome", str(2**64), "--generations", "1"), "--envs-per-genome"),
    (("train", "neat", "--seeds", str(2**64), "--generations", "1"), "--seeds"),
    (("train", "neat", "--generations", str(2**64)), "--generations"),
    (("train", "neat", "--checkpoint-every", str(2**64), "--generations", "1"), "--checkpoint-every"),
    # a folder name longer than the file system's limit
    (("train", "neat", "--logdir", "a" * 300, "--generations", "1", "--pop-size", "4"), "--logdir"),
    # a folder where the INI file should be
    (("train", "neat", "--config", ".", "--generations", "1"), "--config"),
])
def test_more_bad_arguments_name_the_argument(args, names, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(list(args) + ["--json"], capsys)
    assert code == 2 and out == "", (out, err)
    assert f"error: argument {names}" in err, err
    assert not list(tmp_path.rglob("*")), "a failed command left files behind"


def test_reward_weight_help_shows_the_scenario_bound(capsys):
    from prosky.cli import POWER_DBM_RANGE_TEXT, REWARD_WEIGHT_RANGE_TEXT
    from prosky.sim.scenario import MAX_REWARD_WEIGHT, POWER_DBM_RANGE

    assert float(REWARD_WEIGHT_RANGE_TEXT) == MAX_REWARD_WEIGHT
    assert POWER_DBM_RANGE_TEXT == f"[{POWER_DBM_RANGE[0]:g}, {POWER_DBM_RANGE[1]:g}]"
    code, out, _ = run_main(["evaluate", "oracle", "--help"], capsys)
    assert code == 0 and " ".join(out.split()).count(f"in [0, {REWARD_WEIGHT_RANGE_TEXT}]") == 3, out
    assert f"dBm, in {POWER_DBM_RANGE_TEXT}" in " ".join(out.split()), out


def test_choice_options_offer_the_scenario_choices():
    """The literals the CLI keeps (it imports no torch before --help) are the Scenario's choices."""
    from prosky.cli import build_parser
    from prosky.sim.scenario import OBS_STATES, REWARDS

    train_neat = build_parser()._subparsers._group_actions[0].choices["train"]
    neat = train_neat._subparsers._group_actions[0].choices["neat"]
    choices = {a.dest: a.choices for a in neat._actions}
    assert set(choices["obs_state"]) == set(OBS_STATES) and set(choices["reward"]) == set(REWARDS)


def test_train_neat_refuses_bad_resume_and_logdir_without_leftovers(tmp_path):
    junk = tmp_path / "junk.pkl"
    junk.write_bytes(b"not a pickle")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    # keeps its best species from stagnating, so it would never restart
    elitist = _ini(tmp_path, "elitist.ini", {"max_stagnation": "1000\nspecies_elitism = 2"})
    for extra, name in ((("--resume", str(junk), "--logdir", str(tmp_path / "r1")), "--resume"),
                        (("--logdir", str(blocker / "sub")), "--logdir"),
                        (("--logdir", ""), "--logdir: must name a folder"),  # not the default folder
                        (("--logdir", "  "), "--logdir: must name a folder"),
                        (("--config", str(elitist), "--restart-after", "3", "--logdir", str(tmp_path / "r2")),
                         "--restart-after: the config's species_elitism = 2")):
        p = prosky("train", "neat", "--generations", "2", "--pop-size", "8", "--compile", "off",
                   "--no-progress", *extra, check=False, cwd=tmp_path)
        assert p.returncode == 2, (p.stdout, p.stderr)
        assert name in p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["elitist.ini", "file", "junk.pkl"]


def test_a_logdir_that_is_a_dangling_link_is_refused_naming_its_target(tmp_path, capsys):
    (tmp_path / "link").symlink_to(tmp_path / "gone" / "run")
    code, out, err = run_main(["train", "neat", "--generations", "1", "--pop-size", "4", "--compile", "off",
                               "--no-progress", "--logdir", str(tmp_path / "link")], capsys)
    assert code == 2 and f"error: argument --logdir: {tmp_path / 'link'} is a symbolic link to " \
        f"{tmp_path / 'gone' / 'run'}, which does not exist" in err, err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["link"]


def test_a_logdir_without_room_for_its_files_is_refused_before_any_folder_is_made(tmp_path, capsys):
    """Each part of the name fits the file system's limit, the whole path too, but not with the event
    file's name inside: refused, naming --logdir, with no chain of empty folders left behind."""
    from prosky.train.run_neat import NAME_ROOM, _path_max

    limit = _path_max(tmp_path)
    parts, room = [], limit - 30 - len(str(tmp_path))  # 30 bytes short of the limit: no room for the files
    while room > 1:
        parts.append("d" * min(200, room - 1))
        room -= len(parts[-1]) + 1
    deep = tmp_path.joinpath(*parts)
    assert limit - 31 <= len(str(deep)) < limit - 29 and len(str(deep)) + NAME_ROOM > limit
    code, out, err = run_main(["train", "neat", "--generations", "1", "--pop-size", "4", "--compile", "off",
                               "--no-progress", "--logdir", str(deep)], capsys)
    assert code == 2 and "error: argument --logdir: " in err and "the files a run writes in it" in err, err
    assert not list(tmp_path.iterdir()), "a refused run left folders behind"


def test_resume_continues_to_the_same_result(tmp_path, capsys):
    common = ("train", "neat", "--pop-size", "8", "--seed", "3", "--compile", "off", "--no-progress",
              "--json")
    straight = last_json(prosky(*common, "--generations", "4", "--logdir", str(tmp_path / "a")))
    last_json(prosky(*common, "--generations", "2", "--logdir", str(tmp_path / "b")))
    ck = str(tmp_path / "b" / "checkpoint.pkl")
    resumed = last_json(prosky(*common, "--generations", "4", "--resume", ck,
                               "--logdir", str(tmp_path / "c")))
    assert resumed["fitness"] == straight["fitness"] and resumed["env_steps"] == straight["env_steps"]
    again = prosky(*common, "--generations", "2", "--resume", ck, "--logdir", str(tmp_path / "d"),
                   check=False)
    assert again.returncode == 2 and "--generations" in again.stderr
    other = prosky(*common, "--generations", "4", "--resume", ck, "--envs-per-genome", "2",
                   "--logdir", str(tmp_path / "e"), check=False)
    assert other.returncode == 2 and "envs per genome" in other.stderr
    # the checkpoint's generations were evaluated eagerly: a compiled continuation would not be that run
    compiled = ["on" if a == "off" else a for a in common]
    resume = ["--generations", "4", "--resume", ck, "--logdir"]
    code, _, err = run_main([*compiled, *resume, str(tmp_path / "f")], capsys)
    assert code == 2 and "error: argument --compile: the checkpoint's generations were evaluated eagerly" \
        in err, err
    # a folder that holds a run takes no other run, but continues its own
    code, _, err = run_main([*common, "--generations", "4", "--logdir", str(tmp_path / "b")], capsys)
    assert code == 2 and "error: argument --logdir:" in err, err
    assert "already holds a run (checkpoint.pkl, champion.pt, champion.png, events.out." in err
    assert f"or --resume {tmp_path / 'b' / 'checkpoint.pkl'} to continue" in err
    logs_only = tmp_path / "logs"  # event files and no checkpoint: nothing to offer --resume for
    logs_only.mkdir()
    for event in (tmp_path / "b").glob("events.out.tfevents.*"):
        (logs_only / event.name).write_bytes(event.read_bytes())
    code, _, err = run_main([*common, "--generations", "4", "--logdir", str(logs_only)], capsys)
    assert code == 2 and "already holds a run (events.out." in err and "--resume" not in err, err
    code, out, err = run_main([*common, *resume, str(tmp_path / "b")], capsys)
    there = last_json(out)
    assert code == 0 and there["fitness"] == straight["fitness"] and there["checkpoint"] == ck
    assert len(list((tmp_path / "b").glob("events.out.tfevents.*"))) == 2
    assert not {"d", "e", "f"} & {p.name for p in tmp_path.iterdir()}, "refused runs left folders"
    assert sorted(p.name for p in logs_only.iterdir()) == sorted(e.name for e in logs_only.glob("events*"))


def test_compile_auto_follows_a_resumed_checkpoint():
    from prosky.train.run_neat import compile_mode

    assert compile_mode("auto", 49) is False and compile_mode("auto", 50) is True
    assert compile_mode("auto", 1000, {"compile": False}) is False
    assert compile_mode("auto", 10, {"compile": True}) is True
    assert compile_mode("auto", 1000, {}) is True  # a checkpoint from before the mode was recorded
    assert compile_mode("on", 10, {"compile": False}) is True  # explicit: the trainer then refuses
    assert compile_mode("off", 1000) is False


def test_a_stdout_that_takes_no_more_ends_with_a_message_not_a_traceback(tmp_path):
    """A full disk under the redirected stdout exits 1 saying so, as does a closed stdout; a reader that
    went away (`| head`) exits 1 quietly."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    command = [sys.executable, "-m", "prosky.cli", "evaluate", "soa", "--json"]
    if os.path.exists("/dev/full"):
        with open("/dev/full", "w") as full:
            p = subprocess.run(command, stdout=full, stderr=subprocess.PIPE, text=True, env=env, timeout=300)
        assert p.returncode == 1 and "prosky: error: cannot write to stdout (No space left on device)" \
            in p.stderr and "Traceback" not in p.stderr, p.stderr
    r, w = os.pipe()
    os.close(r)  # no reader: the first write gets EPIPE
    p = subprocess.run(command, stdout=w, stderr=subprocess.PIPE, text=True, env=env, timeout=300)
    os.close(w)
    assert p.returncode == 1 and p.stderr == "", p.stderr
    p = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                       timeout=300, preexec_fn=lambda: os.close(1))  # the shell's `>&-`
    assert p.returncode == 1 and p.stderr == "prosky: error: stdout is closed: the result was not written\n"


def test_a_stopped_run_whose_stdout_is_closed_says_both(monkeypatch, capsys):
    from prosky.train.run_neat import RunStopped

    def stops(args):
        raise RunStopped("every population stopped", {"sum_rate_gbps": 1.0})

    monkeypatch.setattr("prosky.cli.cmd_evaluate", stops)
    monkeypatch.setattr(sys, "stdout", None)  # as Python leaves it under the shell's `>&-`
    code, _, err = run_main(["evaluate", "soa", "--json"], capsys)
    assert code == 1 and err == ("prosky: error: every population stopped; stdout is closed: the result was "
                                 "not written\n"), err


def test_bench_runs():
    out = last_json(prosky("bench", "--num-envs", "8", "3", "--steps", "5", "--json"))
    assert out["bench"][0]["num_envs"] == 8 and out["bench"][0]["env_steps_per_s"] > 0
    assert out["env_steps"] == 55 and out["wall_s"] > 0 and len(out["bench"]) == 2


def test_train_neat_tiny_then_evaluate_model(tmp_path):
    logdir = tmp_path / "run"
    out = last_json(prosky("train", "neat", "--scenario", "reference_code", "--generations", "3",
                           "--pop-size", "12", "--seed", "1", "--logdir", str(logdir), "--compile", "off",
                           "--no-progress", "--json"))
    for key in ("sum_rate_gbps", "se_bps_hz", "ee_gbit_per_joule", "rates", "wall_s", "env_steps",
                "champion", "fraction_of_bound"):
        assert key in out, key
    assert out["env_steps"] == 3 * 12 * 300
    assert 0 < out["fraction_of_bound"] <= 1
    assert 0 <= out["steps_meeting_rmin"] <= 300 and out["steps_meeting_rmin"] == \
        out["per_seed"][0]["steps_meeting_rmin"]
    champion = Path(out["champion"])
    assert champion.is_file() and (logdir / "champion.png").is_file()
    trace = tmp_path / "trace.json"
    ev = last_json(prosky("evaluate", "model", str(champion), "--trace", str(trace), "--json"))
    assert ev["sum_rate_gbps"] == pytest.approx(out["sum_rate_gbps"], rel=1e-5)
    t = json.loads(trace.read_text())
    assert len(t["actions"]) == 300 and len(t["se"]) == 300 and len(t["se"][0]) == 4
    assert t["scenario"]["name"] == "reference_code" and t["scenario"]["distance"] == "reference_code"
    # --trace /dev/stdout: the trace goes out on stdout before the result's line, into a pipe or a file
    command = [sys.executable, "-m", "prosky.cli", "evaluate", "model", str(champion), "--trace",
               "/dev/stdout", "--json"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    piped = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300).stdout
    with open(tmp_path / "out.txt", "w") as f:
        subprocess.run(command, stdout=f, env=env, timeout=300, check=True)
    for text in (piped, (tmp_path / "out.txt").read_text()):
        lines = text.strip().splitlines()
        assert json.loads(lines[-2])["actions"] == t["actions"] and last_json(text)["trace"] == "/dev/stdout"
    # and a stdout that fails under the trace fails as under the result: a reader gone, a full disk
    r, w = os.pipe()
    os.close(r)
    p = subprocess.run(command, stdout=w, stderr=subprocess.PIPE, text=True, env=env, timeout=300)
    os.close(w)
    assert p.returncode == 1 and p.stderr == "", p.stderr
    if os.path.exists("/dev/full"):
        with open("/dev/full", "w") as full:
            p = subprocess.run(command, stdout=full, stderr=subprocess.PIPE, text=True, env=env, timeout=300)
        assert p.returncode == 1 and p.stderr == "prosky: error: cannot write to stdout (No space left on " \
            "device)\n", p.stderr
    # the same champion on another power level still runs and reports the override
    ev2 = last_json(prosky("evaluate", "model", str(champion), "--power-dbm", "30", "--json"))
    assert ev2["power_dbm"] == 30 and ev2["sum_rate_gbps"] > ev["sum_rate_gbps"]
    # paper's timing shows the state after each move, never the one before it this champion saw
    bad = prosky("evaluate", "model", str(champion), "--scenario", "paper", check=False)
    assert bad.returncode == 2 and "argument --scenario: " in bad.stderr, bad.stderr
    assert "trained on the state before it" in bad.stderr, bad.stderr
    assert oct(champion.stat().st_mode & 0o777) != oct(0o600), "champion should not be owner-only"


def test_evaluate_model_names_options_it_cannot_apply_and_damaged_champions(tmp_path, capsys, monkeypatch):
    import warnings

    import torch

    code, out, err = run_main(["train", "neat", "--generations", "1", "--pop-size", "4", "--compile", "off",
                               "--no-progress", "--logdir", str(tmp_path / "run"), "--json"], capsys)
    assert code == 0, err
    champion = last_json(out)["champion"]
    # options the stored scenario cannot take, and a trace that cannot be written, name their option
    for extra, name in ((("--num-users", "6"), "--num-users"), (("--layout-seed", "2"), "--layout-seed"),
                        (("--trace", str(tmp_path)), "--trace"),
                        (("--trace", str(tmp_path / "no" / "t.json")), "--trace"),
                        (("--trace", "/proc/prosky-test-trace.json"), "--trace"),
                        (("--trace", str(tmp_path / ("t" * 300))), "--trace"),
                        (("--trace", str(Path(champion) / "t.json")), "--trace")):  # under a file
        code, out, err = run_main(["evaluate", "model", champion, *extra, "--json"], capsys)
        assert code == 2 and f"error: argument {name}:" in err and out == "", err
    # a damaged prosky.json is named as such
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        module = torch.jit.load(champion)
        for blob, flaw in (("{not json", "prosky.json is not valid JSON"), ("{}", "has no 'format'"),
                           (json.dumps({"format": "prosky-champion/1"}), "lacks 'scenario'")):
            damaged = tmp_path / "damaged.pt"
            torch.jit.save(module, str(damaged), _extra_files={"prosky.json": blob})
            code, out, err = run_main(["evaluate", "model", str(damaged), "--json"], capsys)
            assert code == 2 and "error: argument champion:" in err and flaw in err, err
    # modules that are no champion's, under a champion's prosky.json: named before the episode
    meta = {"prosky.json": ""}
    torch.jit.load(champion, _extra_files=meta)

    class Scores(torch.nn.Module):
        def __init__(self, width: int, dtype: torch.dtype, value: float) -> None:
            super().__init__()
            self.width, self.dtype, self.value = width, dtype, value

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.full((x.shape[0], self.width), self.value, dtype=self.dtype)

    for module, flaw in ((Scores(100, torch.float32, 0.0), "returns a torch.float32 tensor of shape "
                                                           "[1, 100]"),
                         (Scores(32, torch.int64, 0.0), "returns a torch.int64 tensor of shape [1, 32]"),
                         (Scores(32, torch.float32, float("nan")), "returns non-finite scores"),
                         (torch.nn.Linear(7, 32), "fails on an observation of shape [1, 11] (RuntimeError: "
                                                  "mat1 and mat2 shapes cannot be multiplied")):
        foreign = tmp_path / "foreign.pt"
        torch.jit.save(torch.jit.script(module), str(foreign), _extra_files=meta)
        code, out, err = run_main(["evaluate", "model", str(foreign), "--json"], capsys)
        assert code == 2 and f"error: argument champion: {foreign}'s module {flaw}" in err, err
    # finite scores while h = 50 only: the UAV starts there and moves every step, and reference_code's
    # observation shows the state before the step's move, so step 2 is the first to see another h
    class LateNaN(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            at_start = (x[:, -1:] == 50.0).to(x.dtype)
            return torch.zeros(x.shape[0], 32, dtype=x.dtype) / at_start.expand(-1, 32)

    late = tmp_path / "late.pt"
    torch.jit.save(torch.jit.script(LateNaN()), str(late), _extra_files=meta)
    code, out, err = run_main(["evaluate", "model", str(late), "--json"], capsys)
    assert code == 2 and f"error: argument champion: {late}'s module returns non-finite scores at step 2 " \
        "of its episode (0 is the first)" in err, err
    # a prosky.json whose counts contradict its own scenario names the champion, not --scenario
    contradicting = json.loads(meta["prosky.json"])
    contradicting["actions"]["n_actions"] = 31
    damaged = tmp_path / "damaged.pt"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.jit.save(torch.jit.load(champion), str(damaged),
                       _extra_files={"prosky.json": json.dumps(contradicting)})
    code, out, err = run_main(["evaluate", "model", str(damaged), "--json"], capsys)
    assert code == 2 and "error: argument champion: " in err and "contradicts itself: its scenario has " \
        "n_actions 32, its 'actions' says 31" in err, err
    # a trace the file system refuses once the episode ran names --trace (exit 2); a full disk is the
    # disk's failure (exit 1)
    import errno

    for number, status in ((errno.EACCES, 2), (errno.ENOSPC, 1)):
        def refuse(*args, number=number, **kwargs):
            raise OSError(number, os.strerror(number))

        monkeypatch.setattr("prosky.train.evaluate.write_text_atomic", refuse)
        code, out, err = run_main(["evaluate", "model", champion, "--trace", str(tmp_path / "t.json")],
                                  capsys)
        assert code == status and os.strerror(number) in err, err
        assert ("error: argument --trace: cannot write " in err) == (status == 2), err
    monkeypatch.undo()
    # the trace may not replace the champion it traces
    code, out, err = run_main(["evaluate", "model", champion, "--trace", champion], capsys)
    assert code == 2 and "error: argument --trace: " in err and "is the champion file itself" in err, err
    assert torch.jit.load(champion) is not None
    # a trace into a FIFO (or /dev/stdout) is written through it, and the FIFO stays one
    import stat
    import threading

    fifo = tmp_path / "trace.fifo"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(json.loads(fifo.read_text())))
    reader.start()
    code, out, err = run_main(["evaluate", "model", champion, "--trace", str(fifo), "--json"], capsys)
    reader.join(timeout=60)
    assert code == 0 and got and len(got[0]["actions"]) == 300 and stat.S_ISFIFO(os.stat(fifo).st_mode), err
    # a file that is no TorchScript archive: the argument named once
    junk = tmp_path / "junk.pt"
    junk.write_text("not a champion")
    code, out, err = run_main(["evaluate", "model", str(junk), "--json"], capsys)
    assert code == 2 and err == f"prosky: error: argument champion: {junk} is not a TorchScript file " \
        "(RuntimeError)\n", err


def _ini(tmp_path: Path, name: str, changes: dict[str, str]) -> str:
    """A copy of the published INI with ``key = value`` lines replaced (a value None drops the line)."""
    from prosky.train.neat_trainer import PUBLISHED_INI

    lines = []
    for line in PUBLISHED_INI.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key in changes:
            if changes[key] is None:
                continue
            line = f"{key} = {changes[key]}"
        lines.append(line)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_config_flaws_name_the_option_that_holds_them(tmp_path, capsys):
    tiny = ["train", "neat", "--generations", "2", "--compile", "off", "--no-progress", "--json"]
    recurrent = _ini(tmp_path, "recurrent.ini", {"feed_forward": "False"})
    code, out, err = run_main([*tiny, "--config", recurrent, "--logdir", str(tmp_path / "a")], capsys)
    assert code == 2 and "error: argument --config: [DefaultGenome] feed_forward: prosky trains and " \
        "compiles feed-forward networks only" in err, err
    # the INI's own flaw is the INI's, even with --pop-size given; --pop-size's is its own
    elitist = _ini(tmp_path, "elitist.ini", {"elitism": "100"})
    code, out, err = run_main([*tiny, "--config", elitist, "--pop-size", "4",
                               "--logdir", str(tmp_path / "b")], capsys)
    assert code == 2 and "error: argument --config: [NEAT] pop_size" in err, err
    code, out, err = run_main([*tiny, "--pop-size", "1", "--logdir", str(tmp_path / "c")], capsys)
    assert code == 2 and "error: argument --pop-size: [NEAT] pop_size" in err, err
    assert not {"a", "b", "c"} & {p.name for p in tmp_path.iterdir()}, "refused runs left folders"
    # a folder, and a file that is no text
    code, out, err = run_main([*tiny, "--config", str(tmp_path), "--logdir", str(tmp_path / "d")], capsys)
    assert code == 2 and f"error: argument --config: {tmp_path} is a folder, not a config file" in err, err
    binary = tmp_path / "binary.ini"
    binary.write_bytes(bytes(range(256)))
    code, out, err = run_main([*tiny, "--config", str(binary), "--logdir", str(tmp_path / "d")], capsys)
    assert code == 2 and f"error: argument --config: {binary} is not UTF-8 text" in err, err
    # values float32 cannot hold: the networks' scores overflow, and no champion can be saved
    huge = _ini(tmp_path, "huge.ini", {"bias_init_mean": "1e300", "bias_max_value": "1e300"})
    code, out, err = run_main([*tiny, "--config", huge, "--pop-size", "4", "--generations", "1",
                               "--logdir", str(tmp_path / "e")], capsys)
    assert code == 2 and "error: argument --config: the champion's network returns non-finite scores" in err
    assert "Traceback" not in err and not (tmp_path / "e" / "champion.pt").exists(), err
    # scores finite at the first observation that overflow later in the episode: refused all the same,
    # naming the step (weights of 3e38: the first step's inputs sum to a negative input of the relus)
    late = _ini(tmp_path, "late.ini", {"weight_init_mean": "3e38", "weight_init_stdev": "0",
                                       "weight_max_value": "1e39", "weight_min_value": "-1e39",
                                       "weight_mutate_rate": "0", "weight_replace_rate": "0"})
    for seeds, whose in (("1", "the champion's network returns"), ("2", "the champion's network (seed ")):
        logdir = tmp_path / f"f{seeds}"
        code, out, err = run_main([*tiny, "--config", late, "--pop-size", "4", "--generations", "1",
                                   "--seeds", seeds, "--logdir", str(logdir)], capsys)
        assert code == 2 and f"error: argument --config: {whose}" in err, err
        assert re.search(r"non-finite scores at step [1-9]\d* of its episode", err), err
        assert "Traceback" not in err and not (logdir / "champion.pt").exists(), err


def test_a_run_ends_where_a_population_reaches_the_fitness_threshold(tmp_path, capsys):
    """As neat-python's Population.run: the generation whose fitness reaches the threshold ends the run
    (a finished run: exit 0, its champion saved, and its checkpoint resumes to the same end)."""
    ini = _ini(tmp_path, "threshold.ini", {"no_fitness_termination": None, "fitness_threshold": "-1e9"})
    run = ["train", "neat", "--generations", "5", "--pop-size", "4", "--seeds", "2", "--compile", "off",
           "--no-progress", "--json", "--config", ini]
    code, out, err = run_main([*run, "--logdir", str(tmp_path / "a")], capsys)
    first = last_json(out)
    assert code == 0, err
    assert first["generations"] == 1 and first["env_steps"] == 2 * 4 * 300
    assert first["stopped_early"].startswith("seed(s) [0, 1] reached the fitness threshold (max fitness >= "
                                             "-1000000000.0, [NEAT]) in generation 1 of 5")
    assert Path(first["champion"]).is_file() and Path(first["checkpoint"]).is_file()
    # the headline numbers are the fittest champion's; the _mean ones are over the two seeds' champions
    bound, rates = first["episode_upper_bound_gbps"], [s["sum_rate_gbps"] for s in first["per_seed"]]
    best = max(first["per_seed"], key=lambda s: s["fitness"])
    assert first["fraction_of_bound"] == pytest.approx(best["sum_rate_gbps"] / bound)
    assert first["fraction_of_bound_mean"] == pytest.approx((rates[0] + rates[1]) / 2 / bound)
    code, out, err = run_main([*run, "--resume", first["checkpoint"], "--logdir", str(tmp_path / "b")],
                              capsys)
    again = last_json(out)
    assert code == 0 and again["generations"] == 1 and again["fitness"] == first["fitness"], err


def test_seeds_that_reach_the_threshold_stop_alone_and_the_exit_status_follows_extinction(tmp_path, capsys):
    """A population reaching the fitness threshold stops there (seed 2 in its first generation, at 565)
    while the others run on: exit 0. With max_stagnation 3 beside it, seeds that go extinct make it
    exit 1, and the summary and stderr say both."""
    solve = {"no_fitness_termination": None, "fitness_threshold": "565"}
    run = ["train", "neat", "--generations", "8", "--pop-size", "10", "--seeds", "4", "--compile", "off",
           "--no-progress", "--json"]
    code, out, err = run_main([*run, "--config", _ini(tmp_path, "solve.ini", solve),
                               "--logdir", str(tmp_path / "a")], capsys)
    summary = last_json(out)
    assert code == 0, err
    assert [(s["generations"], s["stopped_early"]) for s in summary["per_seed"]] == \
        [(8, None), (8, None), (1, "reached the fitness threshold"), (8, None)]
    assert summary["generations"] == 8 and summary["stopped_early"].startswith(
        "seed(s) [2] reached the fitness threshold (max fitness >= 565.0, [NEAT]) in generation 1 of 8")
    assert summary["stopped_early"].endswith("the others ran on to generation 8")
    both = _ini(tmp_path, "both.ini", {**solve, "max_stagnation": "3"})
    code, out, err = run_main([*run, "--config", both, "--logdir", str(tmp_path / "b")], capsys)
    summary = last_json(out)
    assert code == 1 and "all species stagnated" in err and "seed(s) [2] reached the fitness" in err, err
    whys = [s["stopped_early"] or "" for s in summary["per_seed"]]
    assert whys[2] == "reached the fitness threshold" and any("stagnated" in w for w in whys), whys


def test_a_failed_worker_process_is_a_message_not_a_traceback(tmp_path, capsys, monkeypatch):
    from prosky.train.worker import WorkerError

    def killed(*args, **kwargs):
        raise WorkerError("episode worker (pid 1) exited with code -9 before returning its results")

    monkeypatch.setattr("prosky.train.neat_trainer.NeatTrainer.run", killed)
    code, out, err = run_main(["train", "neat", "--generations", "2", "--pop-size", "4", "--compile", "off",
                               "--no-progress", "--logdir", str(tmp_path / "run")], capsys)
    assert code == 1, err
    assert err == "prosky: error: episode worker (pid 1) exited with code -9 before returning its results\n"


def test_running_out_of_memory_is_a_message_not_a_traceback(capsys):
    # 10^15 envs need some 32 PB, beyond any address space: the first allocation fails at once
    code, out, err = run_main(["bench", "--num-envs", str(10**15), "--steps", "2", "--json"], capsys)
    assert code == 1 and out == "" and err.startswith("prosky: error: out of memory (") and \
        "can't allocate memory" in err, err


@pytest.mark.parametrize("args", [
    ["bench", "--steps", str(2**63 - 1)],  # steps x envs: a tensor size past 64 bits
    ["bench", "--num-envs", str(2**63 - 1), "--steps", "2"],
    ["train", "neat", "--envs-per-genome", str(2**63 - 1), "--pop-size", "4", "--generations", "1",
     "--compile", "off", "--no-progress"],  # genomes x envs
])
def test_sizes_past_64_bits_are_out_of_memory_not_a_traceback(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(args + ["--json"], capsys)
    assert code == 1 and out == "" and err.startswith("prosky: error: out of memory ("), err
    assert "Traceback" not in err and not list(tmp_path.rglob("*")), err


@pytest.mark.parametrize("command, target", [
    (["train", "neat", "--generations", "2", "--pop-size", "4", "--compile", "off", "--no-progress"],
     "prosky.train.neat_trainer.NeatTrainer.run"),
    (["evaluate", "soa"], "prosky.baselines.soa.soa"),
])
def test_a_library_fault_is_not_reported_as_a_bad_argument(command, target, tmp_path, capsys, monkeypatch):
    """A ValueError from inside the work is the library's bug: its traceback goes out (exit 1), not
    'prosky: error: argument ...' with exit 2 as for the caller's mistakes (ArgumentError)."""
    def fault(*args, **kwargs):
        raise ValueError("an internal fault")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(target, fault)
    with pytest.raises(ValueError, match="an internal fault"):
        run_main(command + ["--logdir", str(tmp_path / "run")] * (command[0] == "train"), capsys)
    assert "prosky: error" not in capsys.readouterr().err


def test_random_layout_champion_evaluates_with_the_same_options(tmp_path):
    opts = ("--scenario", "random_layout", "--num-users", "5", "--layout-seed", "3")
    out = last_json(prosky("train", "neat", *opts, "--generations", "1", "--pop-size", "6",
                           "--compile", "off", "--no-progress", "--logdir", str(tmp_path / "run"), "--json"))
    ev = last_json(prosky("evaluate", "model", out["champion"], *opts, "--json"))
    assert ev["sum_rate_gbps"] == pytest.approx(out["sum_rate_gbps"], rel=1e-5)
    assert len(ev["rates"]) == 5
    # without --scenario the stored layout runs; a layout option then says how to ask for another
    bad = prosky("evaluate", "model", out["champion"], "--layout-seed", "4", check=False)
    assert bad.returncode == 2 and "argument --layout-seed:" in bad.stderr
    assert "the champion's stored layout runs as it is; give --scenario random_layout" in bad.stderr, \
        bad.stderr


def test_train_neat_seeds_run_on_past_one_that_stagnates(tmp_path):
    """--seeds K: a population whose every species stagnated stops there (neat-python's run of that
    seed would) and the others run on to --generations; the command still exits 1, naming the seeds."""
    ini = (REPO / "prosky" / "data" / "prosky-published.ini").read_text()
    config = tmp_path / "stagnant.ini"
    config.write_text(ini.replace("max_stagnation  = 1000", "max_stagnation  = 3"))
    logdir = tmp_path / "run"
    p = prosky("train", "neat", "--generations", "10", "--pop-size", "10", "--seed", "0", "--seeds", "4",
               "--config", str(config), "--compile", "off", "--no-progress", "--json", "--logdir",
               str(logdir), check=False)
    assert p.returncode == 1, p.stderr
    assert "seed 0: all species stagnated" in p.stderr and "ran on to generation 10" in p.stderr
    out = last_json(p)
    reached = [s["generations"] for s in out["per_seed"]]
    assert out["generations"] == 10 and max(reached) == 10 and min(reached) < 10, reached
    assert [s["stopped_early"] is None for s in out["per_seed"]] == [r == 10 for r in reached]
    assert Path(out["champion"]).is_file() and Path(out["checkpoint"]).is_file()
    # its checkpoint, written with those populations stopped, resumes to the run straight to 12
    common = ("train", "neat", "--generations", "12", "--pop-size", "10", "--seed", "0", "--seeds", "4",
              "--config", str(config), "--compile", "off", "--no-progress", "--json")
    resumed = last_json(prosky(*common, "--resume", out["checkpoint"], "--logdir", str(tmp_path / "r"),
                               check=False))
    straight = last_json(prosky(*common, "--logdir", str(tmp_path / "s"), check=False))
    keys = ("seed", "fitness", "generations", "stopped_early", "sum_rate_gbps")
    assert [[s[k] for k in keys] for s in resumed["per_seed"]] == \
        [[s[k] for k in keys] for s in straight["per_seed"]]
    assert [s["generations"] for s in resumed["per_seed"]] == [r if r < 10 else 12 for r in reached]


def test_train_neat_stops_clearly_when_every_species_stagnates(tmp_path, capsys):
    """neat-python's semantics: with reset_on_extinction False, a population whose every species went
    max_stagnation generations without improving ends the run. The CLI keeps the champion so far,
    prints the summary, names the config fields on stderr and exits 1."""
    ini = (REPO / "prosky" / "data" / "prosky-published.ini").read_text()
    ini = ini.replace("max_stagnation  = 1000", "max_stagnation  = 1")
    assert "max_stagnation  = 1\n" in ini
    config = tmp_path / "stagnant.ini"
    config.write_text(ini)
    logdir = tmp_path / "run"
    p = prosky("train", "neat", "--generations", "60", "--pop-size", "6", "--seed", "2", "--config",
               str(config), "--compile", "off", "--no-progress", "--json", "--logdir", str(logdir),
               check=False)
    assert p.returncode == 1, p.stderr
    assert "max_stagnation" in p.stderr and "reset_on_extinction" in p.stderr and "seed 2" in p.stderr
    assert "--restart-after N restarts such a population" in p.stderr
    out = last_json(p)
    assert out["generations"] < 60 and out["stopped_early"]
    assert Path(out["champion"]).is_file() and (logdir / "champion.png").is_file()
    # --restart-after restarts it instead, on to the last generation, and keeps the champion across
    logdir = tmp_path / "restarted"
    code, stdout, err = run_main(["train", "neat", "--generations", str(out["generations"] + 8), "--pop-size",
                                  "6", "--seed", "2", "--config", str(config), "--restart-after", "1",
                                  "--compile", "off", "--no-progress", "--json", "--logdir", str(logdir)],
                                 capsys)
    assert code == 0, err
    again = last_json(stdout)
    assert again["generations"] == out["generations"] + 8 and not again["stopped_early"]
    assert again["fitness"] >= out["fitness"]  # the same seed's run up to the first restart
    from prosky.train.checkpoint import read_checkpoint

    pop = read_checkpoint(logdir / "checkpoint.pkl")["populations"][0]
    assert pop.config.stagnation.max_stagnation == 1 and pop.config.neat.reset_on_extinction
    assert pop.best_genome.fitness == pytest.approx(again["fitness"])


def test_train_neat_on_another_reward_carries_it_to_champion_and_resume(tmp_path, capsys):
    import torch
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    logdir = tmp_path / "run"
    shaped = ["--rmin", "2.5", "--reward", "paper", "--w-u", "10", "--w-s", "50", "--w-r", "8"]
    code, out, err = run_main(["train", "neat", *shaped, "--generations", "2", "--pop-size", "6",
                               "--compile", "off", "--checkpoint-every", "1", "--no-progress",
                               "--logdir", str(logdir), "--json"], capsys)
    assert code == 0, err
    run = last_json(out)
    acc = EventAccumulator(str(logdir))
    acc.Reload()
    text = acc.Tensors("hyperparameters/text_summary")[0].tensor_proto.string_val[0].decode()
    for row in ("|reward|paper|", "|w_u|10.0|", "|w_s|50.0|", "|w_r|8.0|"):
        assert row in text, text
    # the champion keeps the reward it was trained on: its episode's mean reward is the training fitness,
    # and it is the paper's form with these weights, recomputed from the traced per-user SEs
    trace = tmp_path / "trace.json"
    code, out, err = run_main(["evaluate", "model", run["champion"], "--trace", str(trace), "--json"], capsys)
    assert code == 0, err
    ev = last_json(out)
    assert ev["reward"] == {"kind": "paper", "w_r": 8.0, "w_s": 50.0, "w_u": 10.0}
    assert ev["mean_reward"] == pytest.approx(run["fitness"], rel=1e-5)
    se = torch.tensor(json.loads(trace.read_text())["se"], dtype=torch.float64)  # [300, 4]
    sat = se >= 2.5
    paper = 8 * se.sum(1) * sat.all(1) + 50 * sat.sum(1) + 10 * torch.where(sat, 0.0, se).sum(1)
    assert ev["mean_reward"] == pytest.approx(paper.mean().item(), rel=1e-4)
    # the published code's reward, asked for on the same champion: another mean reward, the same sum rate
    code, out, err = run_main(["evaluate", "model", run["champion"], "--reward", "reference_code",
                               "--w-u", "1", "--json"], capsys)
    assert code == 0, err
    published = last_json(out)
    assert published["reward"]["kind"] == "reference_code"
    assert published["sum_rate_gbps"] == ev["sum_rate_gbps"]
    code_reward = 8 * se.sum(1) * sat.all(1) + 50 * sat.sum(1) + se.sum(1)
    assert published["mean_reward"] == pytest.approx(code_reward.mean().item(), rel=1e-4)
    assert published["mean_reward"] != pytest.approx(ev["mean_reward"], rel=1e-3)
    # a weight that would overflow the float32 rewards is refused before the episode, naming its option
    bad_trace = tmp_path / "bad.json"
    code, out, err = run_main(["evaluate", "model", run["champion"], "--w-r", "1e35", "--trace",
                               str(bad_trace), "--json"], capsys)
    assert code == 2 and "error: argument --w-r:" in err and not bad_trace.exists(), err
    # resuming without the reward options would train another scenario: refused, naming the field
    code, out, err = run_main(["train", "neat", "--rmin", "2.5", "--generations", "3", "--pop-size", "6",
                               "--compile", "off", "--no-progress", "--resume",
                               str(logdir / "checkpoint.pkl"), "--logdir", str(logdir), "--json"], capsys)
    assert code == 2 and "error: argument --resume:" in err and "scenario reward: 'paper' -> " in err, err



def test_negative_numbers_in_any_form_are_values_not_options(capsys):
    """argparse takes -inf and -nan for options ("expected one argument"), and before 3.13 -1e300 too:
    each value now reaches its own rule."""
    for value, rule in (("-1e300", "power_dbm: must lie in [-100.0, 100.0] dBm"), ("-inf", "must be finite"),
                        ("-NaN", "must be finite")):
        code, _, err = run_main(["evaluate", "soa", "--power-dbm", value], capsys)
        assert code == 2 and "argument --power-dbm: " in err and rule in err, err
    code, _, err = run_main(["evaluate", "soa", "--rmin", "-2e0"], capsys)
    assert code == 2 and "rmin: must be >= 0" in err, err

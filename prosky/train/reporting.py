"""Training reporters shared by NEAT and DQN: TensorBoard event files and a tqdm progress bar."""

from __future__ import annotations

import json
import math
from pathlib import Path


class TrainingReporter:
    """Listener interface of a training loop; every hook is a no-op by default."""

    def on_start(self, hparams: dict, total: int) -> None:
        """Called once with the run's hyperparameters and its length (generations or episodes)."""

    def on_metrics(self, step: int, metrics: dict[str, float]) -> None:
        """Called after each generation / episode with tagged scalars such as 'charts/SPS'."""

    def on_end(self, summary: dict) -> None:
        """Called once with the final summary."""


class TensorBoardReporter(TrainingReporter):
    """Writes scalars (tags grouped as charts/..., losses/..., neat/...) and the hyperparameters as text.

    `purge_step` (a resumed run: the first step it writes) hides from TensorBoard the events of earlier
    files in the folder from that step on: the steps a run logged after its last checkpoint, which the
    resumed run writes again."""

    def __init__(self, logdir: str | Path, purge_step: int | None = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.logdir = Path(logdir)
        self.writer = SummaryWriter(log_dir=str(self.logdir), purge_step=purge_step)

    def on_start(self, hparams: dict, total: int) -> None:
        table = "|param|value|\n|-|-|\n" + "\n".join(f"|{k}|{_fmt(v)}|" for k, v in hparams.items())
        self.writer.add_text("hyperparameters", table, 0)
        self.writer.flush()

    def on_metrics(self, step: int, metrics: dict[str, float]) -> None:
        for tag, value in metrics.items():
            if value is not None and math.isfinite(value):
                self.writer.add_scalar(tag, value, step)

    def on_end(self, summary: dict) -> None:
        self.writer.add_text("summary", "```\n" + json.dumps(summary, indent=1, default=str) + "\n```", 0)
        self.writer.flush()
        self.writer.close()


class ProgressReporter(TrainingReporter):
    """A tqdm progress bar showing the best fitness (for the CLI; the library itself never prints)."""

    def __init__(self, desc: str = "train", disable: bool = False) -> None:
        self.desc, self.disable, self.bar = desc, disable, None

    def on_start(self, hparams: dict, total: int) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=self.desc, disable=self.disable, leave=False, dynamic_ncols=True)

    def on_metrics(self, step: int, metrics: dict[str, float]) -> None:
        if self.bar is not None:
            shown = {k.split("/")[-1]: f"{v:.4g}" for k, v in metrics.items()
                     if k in ("charts/best_fitness", "charts/sum_rate_gbps", "charts/SPS")}
            self.bar.set_postfix(shown, refresh=False)
            self.bar.update(1)

    def on_end(self, summary: dict) -> None:
        if self.bar is not None:
            self.bar.close()


def _fmt(v) -> str:
    return json.dumps(v, default=str) if isinstance(v, (dict, list, tuple)) else str(v)

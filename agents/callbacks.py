"""Training callbacks (``EvalHistory`` overrides only ``_on_step``; the progress bar also opens
and closes its bar at the start and end of training).

* :class:`ProgressBar` — a tqdm bar over the timestep budget (SB3's own ``progress_bar=True``
  needs ``rich``; tqdm is a dependency of this package, so it always works).
* :class:`EvalHistory` — at the first step and every ``eval_freq`` environment steps, evaluates the
  deterministic policy with :func:`agents.evaluate.evaluate_policy`, appends a row to
  ``evaluations.csv``/``evaluations.json`` and the TensorBoard log, and saves the best model
  (lowest objective among evaluations where every episode was on time; before any such
  evaluation, the highest mean return). An ``on_evaluation`` hook sees each evaluation and
  may stop training (``limetime tune`` reports to Optuna and prunes through it).

Every file is written atomically (:func:`save_model`, :func:`limetime_env.cliutil.atomic_path`):
an interrupted run leaves the previous version of each file, never half of one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from agents.evaluate import Evaluation
from limetime_env.cliutil import atomic_path, atomic_write_text

EVAL_COLUMNS = (
    "timesteps",
    "wall_s",
    "mean_return",
    "energy_MJ",
    "comfort_MJ",
    "objective_MJ",
    "arrival_s",
    "lateness_s",
    "interventions",
    "on_time_rate",
    "gap_pct",
    "best",
)
"""Columns of ``evaluations.csv`` (and keys of each ``evaluations.json`` row)."""


def save_model(model: Any, path: str | Path) -> Path:
    """``model.save(path)`` (an SB3 model, ``.zip``) written under a temporary name in the
    same folder and renamed into place when complete."""
    with atomic_path(path, suffix=".zip") as tmp:
        model.save(tmp)
    return Path(path)


def save_vec_normalize(vec_normalize: Any, path: str | Path) -> Path:
    """``VecNormalize.save(path)``, atomically (as :func:`save_model`)."""
    with atomic_path(path) as tmp:
        vec_normalize.save(str(tmp))
    return Path(path)


class ProgressBar(BaseCallback):
    """A tqdm progress bar over ``total`` timesteps."""

    def __init__(self, total: int, desc: str = "train") -> None:
        super().__init__()
        self.total = int(total)
        self.desc = desc
        self._bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(total=self.total, desc=self.desc, unit="step", dynamic_ncols=True)

    def _on_step(self) -> bool:
        if self._bar is not None:
            self._bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Close the bar (also after an interrupted ``learn``, which skips the end hook)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class EvalHistory(BaseCallback):
    """Periodic deterministic evaluation with a history on disk and a best-model checkpoint.

    Args:
        evaluate: ``evaluate(model) -> Evaluation``; called with the model being trained.
        eval_freq: Evaluate every this many environment steps (summed over the vector envs).
        run_dir: Where ``evaluations.csv``, ``evaluations.json`` and ``best_model.zip`` go.
        max_wall_s: Stop training after this wall time [s] (``None``: no limit).
        on_evaluation: ``on_evaluation(evaluation, row) -> bool``, called after each
            evaluation is recorded (``row``: its ``evaluations.csv`` row); ``False`` stops
            training at that step. ``None``: no hook.
    """

    def __init__(
        self,
        evaluate: Callable[[Any], Evaluation],
        eval_freq: int,
        run_dir: str | Path,
        max_wall_s: float | None = None,
        on_evaluation: Callable[[Evaluation, dict[str, Any]], bool] | None = None,
    ) -> None:
        super().__init__()
        self.evaluate = evaluate
        self.eval_freq = max(int(eval_freq), 1)
        self.run_dir = Path(run_dir)
        self.max_wall_s = max_wall_s
        self.on_evaluation = on_evaluation
        self.stopped = False  # on_evaluation asked to stop training
        self.rows: list[dict[str, Any]] = []
        self.best_key: tuple[int, float] | None = None
        self._next = self.eval_freq
        self._start = time.perf_counter()

    def _on_step(self) -> bool:
        if self.n_calls == 1:  # first step: the starting policy (a clone, when fine-tuning)
            self._start = time.perf_counter()
            self._next = self.num_timesteps + self.eval_freq
            self.evaluate_now()
        wall = time.perf_counter() - self._start
        out_of_time = self.max_wall_s is not None and wall >= self.max_wall_s
        if self.num_timesteps >= self._next or out_of_time:
            self._next += self.eval_freq
            self.evaluate_now()
        return not (out_of_time or self.stopped)

    def evaluate_now(self) -> dict[str, Any]:
        """Evaluate, record a row, update the best model, call ``on_evaluation``; returns the
        row."""
        evaluation = self.evaluate(self.model)
        summary = evaluation.summary()
        row = {key: summary.get(key) for key in EVAL_COLUMNS}
        row["timesteps"] = int(self.num_timesteps)
        row["wall_s"] = round(time.perf_counter() - self._start, 3)
        row["mean_return"] = summary["return"]
        # Best: all episodes on time first, then the lowest objective (or the highest return).
        all_on_time = summary["on_time_rate"] >= 1.0
        score = -summary["objective_MJ"] if all_on_time else summary["return"]
        key = (int(all_on_time), score if math.isfinite(score) else -math.inf)
        row["best"] = self.best_key is None or key > self.best_key
        if row["best"]:
            self.best_key = key
            save_model(self.model, self.run_dir / "best_model.zip")
            vec_normalize = self.model.get_vec_normalize_env()
            if vec_normalize is not None:
                save_vec_normalize(vec_normalize, self.run_dir / "best_vecnormalize.pkl")
        self.rows.append(row)
        for name in ("objective_MJ", "energy_MJ", "on_time_rate", "gap_pct", "arrival_s"):
            if row.get(name) is not None:
                self.logger.record(f"eval/{name}", row[name])
        self.logger.record("eval/mean_return", row["mean_return"])
        self._write()
        if self.on_evaluation is not None and not self.on_evaluation(evaluation, row):
            self.stopped = True
        return row

    def _write(self) -> None:
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=list(EVAL_COLUMNS))
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_text(self.run_dir / "evaluations.csv", text.getvalue())
        atomic_write_text(self.run_dir / "evaluations.json", json.dumps(self.rows, indent=1))

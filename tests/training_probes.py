"""Callbacks that tests add to a real `vsigd fit` run in a subprocess (PYTHONPATH=tests) to see
inside it: which objects each rank trained on, and when training has begun."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L


class RecordObjects(L.Callback):
    """Writes ``<out>/objects_rank<r>.json``: {epoch: [object ids of this rank's batches]}."""

    def __init__(self, out: str):
        self.out, self.seen = Path(out), {}

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        self.seen.setdefault(str(trainer.current_epoch), []).extend(batch["object_id"])

    def on_train_epoch_end(self, trainer, pl_module):
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / f"objects_rank{trainer.global_rank}.json"
        path.write_text(json.dumps(self.seen))


class MarkStep(L.Callback):
    """Creates ``path`` once training reaches global step ``step`` (a test waits for it before
    it signals the process)."""

    def __init__(self, path: str, step: int = 5):
        self.path, self.step = Path(path), step

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        if trainer.global_step >= self.step and not self.path.exists():
            self.path.write_text(str(trainer.global_step))

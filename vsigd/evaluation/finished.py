"""An evaluation's finished objects, kept as it goes, so that a killed evaluation resumes.

``<out>/finished/<object>.json`` holds one object's report rows, written atomically when the
object is done; ``<out>/finished/settings.json`` the settings they were made with. Rerun the
same command (after a kill, a lost node, a full disk) and the stored objects are read back and
only the rest are evaluated; their results are the same either way, as every draw is seeded by
the run's seed and the object. A rerun with other settings is refused, naming what differs.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from vsigd.utils.files import write_json_atomic

FOLDER = "finished"
SETTINGS = "settings.json"


def _comparable(settings: dict) -> dict:
    """The settings as JSON gives them back (tuples as lists, paths as strings)."""
    return json.loads(json.dumps(settings, default=str))


class FinishedObjects:
    def __init__(self, out_dir, settings: dict):
        """``settings``: everything that changes an object's rows (not the worker count, the
        object limit or the progress bar)."""
        self.folder = Path(out_dir) / FOLDER
        settings = _comparable(settings)
        path = self.folder / SETTINGS
        if path.is_file():
            before = json.loads(path.read_text())
            changed = sorted(k for k in set(before) | set(settings)
                             if before.get(k) != settings.get(k))
            if changed:
                shown = ", ".join(f"{k}: {before.get(k)!r} then, {settings.get(k)!r} now"
                                  for k in changed[:6])
                raise ValueError(f"{self.folder} holds objects evaluated with other settings "
                                 f"({shown}); rerun with those to resume, write to another "
                                 f"--out, or remove {self.folder} to start over")
        else:
            write_json_atomic(path, settings)

    def _path(self, object_id: str) -> Path:
        # ids become file names: other characters replaced, a hash keeps them apart
        safe = re.sub(r"[^\w.-]", "_", object_id)[:80]
        digest = hashlib.sha1(object_id.encode()).hexdigest()[:8]
        return self.folder / f"{safe}-{digest}.json"

    def rows(self, object_id: str) -> list[dict] | None:
        """The stored rows of ``object_id``, or None when it has not been finished."""
        path = self._path(object_id)
        if not path.is_file():
            return None
        record = json.loads(path.read_text())
        return record["rows"] if record.get("object_id") == object_id else None

    def store(self, object_id: str, rows: list[dict]) -> None:
        write_json_atomic(self._path(object_id), {"object_id": object_id, "rows": rows},
                          indent=None)

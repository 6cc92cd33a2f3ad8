"""vsigd.evaluation.paired: the paired per-object SR difference between two evaluate reports."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from vsigd.evaluation import paired as paired_sr


def _report(folder: Path, rows):
    folder.mkdir()
    with (folder / "per_object.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["object_id", "method", "label", "sr"])
        w.writeheader()
        for object_id, method, label, sr in rows:
            w.writerow({"object_id": object_id, "method": method, "label": label, "sr": sr})
    return folder


def test_paired_difference_and_its_standard_error(tmp_path, capsys):
    a = _report(tmp_path / "a", [("mug", "ours+gropt", "1024 points", 0.50),
                                 ("bottle", "ours+gropt", "1024 points", 0.90),
                                 ("bowl", "ours+gropt", "1024 points", 0.70),
                                 ("hat", "ours+gropt", "1024 points", 1.00)])  # only in A
    b = _report(tmp_path / "b", [("mug", "ours+gropt", "1024 points", 0.60),
                                 ("bottle", "ours+gropt", "1024 points", 0.90),
                                 ("bowl", "ours+gropt", "1024 points", 0.90),
                                 ("mug", "ours", "1024 points", 0.40)])  # a method only in B
    n, mean_a, mean_b, diff, se = paired_sr.paired_difference(
        paired_sr.per_object_sr(a)[("ours+gropt", "1024 points")],
        paired_sr.per_object_sr(b)[("ours+gropt", "1024 points")])
    # differences 0.1, 0.0, 0.2 over the three shared objects: mean 0.1, sd 0.1, s.e. 0.1/sqrt 3
    assert n == 3
    assert mean_a == pytest.approx(0.7) and mean_b == pytest.approx(0.8)
    assert diff == pytest.approx(0.1)
    assert se == pytest.approx(0.1 / math.sqrt(3))
    paired_sr.main([str(a), str(b)])
    out = capsys.readouterr().out
    assert "paired +10.0 points (s.e. 5.8)" in out
    assert "ours " not in out  # the method only B holds is not compared


def test_a_folder_without_a_report_is_named(tmp_path):
    with pytest.raises(SystemExit, match="per_object.csv: not found"):
        paired_sr.per_object_sr(tmp_path)

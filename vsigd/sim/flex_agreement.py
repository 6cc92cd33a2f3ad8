"""Agreement of the grasp simulator with ACRONYM's FleX labels on every object of a built dataset.

    python -m vsigd.sim.flex_agreement --data data/acronym_subset --workers 2 \\
        --out reports/flex_agreement
    # a subset, another protocol, an override:
    python -m vsigd.sim.flex_agreement --data data/acronym_subset --splits val \\
        --limit 3 sim.protocol=lift sim.finger_force_per_kg=200 --out reports/flex_lift

Per grasp file of the dataset (a ``data_prep`` build of ACRONYM: its manifest's objects, one per
grasp file), ``--grasps-per-file`` grasps are drawn, half FleX successes and half failures
where the file has enough of each (seeded by ``--seed`` and the object id, so a grasp file
gets the same grasps whatever else is run), simulated with ``GraspSimulator`` and compared
with the FleX labels stored in the shards (``grasps/success``). Because the draw is balanced,
the plain accuracy of a file is close to its balanced accuracy; the whole file's FleX success
rate is reported as ``label_success_rate``.

Outputs in ``--out`` (all but the journal written atomically):

- ``per_object.jsonl``: the journal, one line per finished grasp file, appended as it goes. A
  rerun with the same settings skips the files already in it (files that raised are retried),
  so a killed run resumes; ``--restart`` starts afresh. Each line keeps the drawn indices and
  the simulator's reason per grasp, for later analysis.
- ``per_object.csv``: object id, category, split, mass, label success rate, TPR, TNR, balanced
  accuracy, the counts of each simulator reason, seconds, and the error of a file that raised.
- ``summary.json``: pooled balanced accuracy / TPR / TNR (confusions summed over the files),
  per category, per mass decade, the median and worst file, the fraction of files at >= 0.80,
  the speed, and the settings (SimConfig dict, command line).
- ``agreement_vs_mass.png``: balanced accuracy, TPR and TNR against the object's mass (log
  axis), coloured by category. The known failure mode: TPR falls on heavy objects, TNR on
  very light ones.

A file whose reading or simulation raises is recorded with its error and skipped; the run goes
on. ``--objects-file`` (one id a line: a manifest id ``<Category>_<ShapeNetSemId>_<scale>`` or a
ShapeNetSem id for all of its files; ``#`` starts a comment) and ``--limit`` (the first N files
after the other filters, sorted by id) select a subset.
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
import time
import zlib
from pathlib import Path

import numpy as np

from vsigd.sim import GraspSimulator, SimConfig
from vsigd.sim.agreement import agreement
from vsigd.sim.simulator import PROTOCOL_REASONS
from vsigd.utils.files import atomic_path, write_json_atomic, write_text_atomic

JOURNAL = "per_object.jsonl"
SETTINGS = "settings.json"  # what the journal's lines were simulated with
TARGET = 0.80  # balanced accuracy a file should reach (docs/simulator.md)
MASS_BINS_KG = (0.0, 0.001, 0.01, 0.1, float("inf"))  # < 1 g, 1-10 g, 10-100 g, >= 100 g
SPLITS = ("train", "val", "test")


# --- sampling and rates ---------------------------------------------------------------------

def object_rng(seed: int, object_id: str) -> np.random.Generator:
    """A stream for one grasp file: independent of the order and of the subset run."""
    return np.random.default_rng([seed, zlib.crc32(object_id.encode())])


def balanced_indices(labels, n: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted indices of ``n`` grasps, half label successes and half failures where the labels
    allow it; the class that has too few gives all it has and the other fills up to ``n``."""
    labels = np.asarray(labels, dtype=bool).ravel()
    if n < 1:
        raise ValueError(f"grasps per file: expected a positive number, got {n}")
    if n >= labels.size:
        return np.arange(labels.size)
    pos, neg = np.flatnonzero(labels), np.flatnonzero(~labels)
    n_pos = min(pos.size, n // 2)
    n_neg = min(neg.size, n - n_pos)
    n_pos = min(pos.size, n - n_neg)
    return np.sort(np.concatenate([rng.choice(pos, n_pos, replace=False),
                                   rng.choice(neg, n_neg, replace=False)]))


def rates(confusion: dict) -> dict:
    """TPR, TNR, balanced accuracy (mean of the defined ones) and accuracy of a confusion."""
    tp, fp = confusion["true_positive"], confusion["false_positive"]
    fn, tn = confusion["false_negative"], confusion["true_negative"]
    n = tp + fp + fn + tn
    tpr = tp / (tp + fn) if tp + fn else float("nan")
    tnr = tn / (tn + fp) if tn + fp else float("nan")
    defined = [r for r in (tpr, tnr) if not np.isnan(r)]
    return {"grasps": n, "balanced_accuracy": float(np.mean(defined)) if defined else float("nan"),
            "true_positive_rate": tpr, "true_negative_rate": tnr,
            "accuracy": (tp + tn) / n if n else float("nan"),
            "label_positives": tp + fn, "label_negatives": tn + fp,
            "confusion": dict(confusion)}


def pooled(records: list[dict]) -> dict:
    keys = ("true_positive", "false_positive", "false_negative", "true_negative")
    return rates({k: sum(r["confusion"][k] for r in records) for k in keys})


def object_stats(records: list[dict]) -> dict:
    """Per-file balanced accuracies: mean, median, worst, fraction at >= TARGET."""
    ba = np.array([r["balanced_accuracy"] for r in records], dtype=float)
    ok = [r for r, b in zip(records, ba, strict=True) if np.isfinite(b)]
    if not ok:
        return {"objects": len(records)}
    ordered = sorted(ok, key=lambda r: (r["balanced_accuracy"], r["object_id"]))
    brief = ("object_id", "category", "split", "mass", "balanced_accuracy",
             "true_positive_rate", "true_negative_rate")
    finite = ba[np.isfinite(ba)]
    return {"objects": len(records), "mean_balanced_accuracy": float(finite.mean()),
            "median_balanced_accuracy": float(np.median(finite)),
            "median_object": {k: ordered[(len(ordered) - 1) // 2][k] for k in brief},
            "worst_object": {k: ordered[0][k] for k in brief},
            f"fraction_at_least_{TARGET:.2f}": float((finite >= TARGET).mean())}


# --- dataset ----------------------------------------------------------------------------------

def read_objects_file(path) -> list[str]:
    ids = []
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            ids.append(line)
    return ids


def select_objects(manifest: dict, splits, categories=None, wanted=None, limit=None) -> list:
    """[(object_id, shard, split, category)] of the usable files chosen, sorted by id."""
    from vsigd.data.shards import split_objects

    chosen = []
    for split in splits:
        for oid, shard in split_objects(manifest, split):
            chosen.append((oid, shard, split, manifest["objects"][oid].get("category", "")))
    if categories:
        chosen = [c for c in chosen if c[3] in categories]
    if wanted is not None:
        def shape_id(oid):  # <Category>_<ShapeNetSemId>_<scale>
            parts = oid.split("_")
            return parts[1] if len(parts) >= 3 else oid

        known = set(manifest["objects"]) | {shape_id(o) for o in manifest["objects"]}
        unknown = [w for w in wanted if w not in known]
        if unknown:
            raise ValueError(f"--objects-file: not in the dataset's manifest: "
                             f"{', '.join(unknown[:10])}{' ...' if len(unknown) > 10 else ''}")
        wanted = set(wanted)
        chosen = [c for c in chosen if c[0] in wanted or shape_id(c[0]) in wanted]
    chosen.sort()
    return chosen[:limit] if limit is not None else chosen


# --- the journal ------------------------------------------------------------------------------

def settings_key(data: Path, grasps_per_file: int, seed: int, config: SimConfig) -> dict:
    """What a journal line depends on: a rerun with other values may not reuse it."""
    return {"data": str(data.resolve()), "grasps_per_file": grasps_per_file, "seed": seed,
            "sim_config": config.to_dict()}


def load_journal(out: Path) -> dict:
    """{object_id: record} of the journal's complete lines (the last of each id). A line cut
    short by a killed run is dropped and the journal rewritten without it."""
    path = out / JOURNAL
    if not path.exists():
        return {}
    records, bad = {}, 0
    text = path.read_text()
    for line in text.splitlines():
        try:
            r = json.loads(line)
            records[r["object_id"]] = r
        except (json.JSONDecodeError, KeyError, TypeError):
            bad += 1
    if bad or (text and not text.endswith("\n")):
        print(f"{path}: dropped {bad} incomplete line(s)", file=sys.stderr)
        write_text_atomic(path, "".join(json.dumps(r) + "\n" for r in records.values()))
    return records


def append_journal(out: Path, record: dict) -> None:
    with open(out / JOURNAL, "a") as f:
        f.write(json.dumps(record, default=_plain) + "\n")
        f.flush()
        os.fsync(f.fileno())


def json_safe(o):
    """``o`` with NaN and infinities as None: summary.json is read by more than Python."""
    if isinstance(o, dict):
        return {k: json_safe(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [json_safe(v) for v in o]
    if isinstance(o, float | np.floating):
        return float(o) if np.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"cannot write {type(o).__name__} to JSON")


# --- one grasp file ---------------------------------------------------------------------------

def evaluate_object(reader, oid: str, shard: str, split: str, category: str,
                    simulator: GraspSimulator, n: int, seed: int, workers: int) -> dict:
    """The journal record of one grasp file; an exception is recorded, not raised."""
    from vsigd.data.objects import read_object

    start = time.perf_counter()
    record = {"object_id": oid, "category": category, "split": split, "mass": float("nan"),
              "friction": float("nan"), "error": None}
    try:
        obj = read_object(reader.group(shard, oid), oid)
        record.update(category=obj.category or category, mass=obj.mass, friction=obj.friction,
                      label_success_rate=float(obj.success.mean()),
                      file_grasps=int(obj.success.size))
        index = balanced_indices(obj.success, n, object_rng(seed, oid))
        res = simulator.evaluate(obj.mesh, obj.grasps[index], mass=obj.mass,
                                 friction=obj.friction, workers=workers)
        agree = agreement(res.success, obj.success[index])
        record.update(rates(agree["confusion"]))
        record.update(sim_success_rate=agree["sim_success_rate"], counts=res.counts(),
                      timings={k: res.timings[k] for k in
                               ("total_s", "decomposition_s", "decomposition_cached",
                                "collision_pieces", "simulated_grasps")},
                      indices=index.tolist(), reasons=res.reason.tolist())
    except Exception as e:  # one bad object must not end a run of a hundred
        record["error"] = f"{type(e).__name__}: {e}"
    record["seconds"] = time.perf_counter() - start
    return record


# --- outputs ----------------------------------------------------------------------------------

def write_csv(path: Path, records: list[dict], reasons) -> None:
    import csv
    import io

    cols = ["object_id", "category", "split", "mass_kg", "friction", "label_success_rate",
            "grasps", "label_positives", "label_negatives", "balanced_accuracy", "tpr", "tnr",
            "accuracy", "sim_success_rate", "tp", "fp", "fn", "tn",
            *[f"n_{r}" for r in reasons], "seconds", "error"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)

    def num(v, digits=4):
        return "" if v is None or (isinstance(v, float) and np.isnan(v)) else round(v, digits)

    for r in records:
        c, counts = r.get("confusion", {}), r.get("counts", {})
        w.writerow([r["object_id"], r["category"], r["split"], num(r["mass"], 7),
                    num(r["friction"]), num(r.get("label_success_rate")), r.get("grasps", ""),
                    r.get("label_positives", ""), r.get("label_negatives", ""),
                    num(r.get("balanced_accuracy")), num(r.get("true_positive_rate")),
                    num(r.get("true_negative_rate")), num(r.get("accuracy")),
                    num(r.get("sim_success_rate")), c.get("true_positive", ""),
                    c.get("false_positive", ""), c.get("false_negative", ""),
                    c.get("true_negative", ""), *[counts.get(k, "") for k in reasons],
                    num(r["seconds"], 2), r["error"] or ""])
    write_text_atomic(path, buf.getvalue())


def mass_bin_label(lo: float, hi: float) -> str:
    def g(x):
        return f"{x * 1000:g} g"
    if lo <= 0:
        return f"< {g(hi)}"
    return f">= {g(lo)}" if np.isinf(hi) else f"{g(lo)} - {g(hi)}"


def summarize(done: list[dict], failed: list[dict], settings: dict) -> dict:
    categories = sorted({r["category"] for r in done})
    by_mass = {}
    for lo, hi in zip(MASS_BINS_KG[:-1], MASS_BINS_KG[1:], strict=True):
        inside = [r for r in done if lo <= r["mass"] < hi]
        if inside:
            by_mass[mass_bin_label(lo, hi)] = {**pooled(inside), "objects": len(inside)}
    seconds = sum(r["seconds"] for r in done)
    physics = sum(r["timings"]["total_s"] - r["timings"]["decomposition_s"] for r in done)
    grasps = sum(r["grasps"] for r in done)
    return {
        "pooled": pooled(done) if done else None,
        "objects": object_stats(done),
        "per_category": {c: {**pooled([r for r in done if r["category"] == c]),
                             **object_stats([r for r in done if r["category"] == c])}
                         for c in categories},
        "per_split": {s: {**pooled([r for r in done if r["split"] == s]),
                          **object_stats([r for r in done if r["split"] == s])}
                      for s in SPLITS if any(r["split"] == s for r in done)},
        "by_mass": by_mass,
        "errors": [{"object_id": r["object_id"], "error": r["error"]} for r in failed],
        "speed": {"grasps": grasps, "seconds": seconds,
                  "grasps_per_s": grasps / seconds if seconds else float("nan"),
                  "grasps_per_s_without_decomposition": grasps / physics if physics else
                  float("nan"),
                  "note": "each file timed in the run that simulated it (a resumed run "
                          "keeps the first run's times), reading and decomposition included "
                          "unless said otherwise"},
        "settings": settings,
    }


def plot(path: Path, done: list[dict], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")  # headless
    import matplotlib.pyplot as plt

    categories = sorted({r["category"] for r in done})
    colours = {c: plt.get_cmap("tab10")(i % 10) for i, c in enumerate(categories)}
    panels = (("balanced_accuracy", "balanced accuracy"), ("true_positive_rate", "TPR"),
              ("true_negative_rate", "TNR"))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), sharex=True)
    for ax, (key, label) in zip(axes, panels, strict=True):
        for c in categories:
            rs = [r for r in done if r["category"] == c and np.isfinite(r[key])]
            ax.scatter([r["mass"] * 1000 for r in rs], [r[key] for r in rs], s=22,
                       color=colours[c], label=c, alpha=0.8, edgecolors="none")
        ax.set_xscale("log")
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("object mass (g)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.25)
        if key == "balanced_accuracy":
            ax.axhline(TARGET, color="k", lw=0.8, ls="--")
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def fmt(v, digits=3) -> str:
    return "  -  " if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.{digits}f}"


def print_tables(summary: dict) -> None:
    at = f"fraction_at_least_{TARGET:.2f}"
    head = (f"{'':14s} {'files':>5s} {'grasps':>6s} {'bal.acc':>7s} {'TPR':>6s} {'TNR':>6s}"
            f" {'median':>7s} {'worst':>6s} {'>=' + format(TARGET, '.2f'):>6s}")
    print("\nagreement with FleX (pooled over the drawn grasps; median, worst and the fraction "
          f"at >= {TARGET:.2f} over files)")
    print(head)
    rows = [(c, s) for c, s in summary["per_category"].items()]
    rows.append(("pooled", {**summary["pooled"], **summary["objects"]}))
    for name, s in rows:
        worst = s.get("worst_object", {}).get("balanced_accuracy")
        print(f"{name:14s} {s['objects']:5d} {s['grasps']:6d} {fmt(s['balanced_accuracy']):>7s}"
              f" {fmt(s['true_positive_rate']):>6s} {fmt(s['true_negative_rate']):>6s}"
              f" {fmt(s.get('median_balanced_accuracy')):>7s} {fmt(worst):>6s}"
              f" {fmt(s.get(at), 2):>6s}")
    print("\nby object mass (pooled)")
    print(f"{'':14s} {'files':>5s} {'grasps':>6s} {'bal.acc':>7s} {'TPR':>6s} {'TNR':>6s}")
    for name, s in summary["by_mass"].items():
        print(f"{name:14s} {s['objects']:5d} {s['grasps']:6d} {fmt(s['balanced_accuracy']):>7s}"
              f" {fmt(s['true_positive_rate']):>6s} {fmt(s['true_negative_rate']):>6s}")
    o = summary["objects"]
    if "worst_object" in o:
        w, m = o["worst_object"], o["median_object"]
        print(f"\nworst file:  {w['object_id']} ({w['category']}, {w['mass'] * 1000:.1f} g): "
              f"balanced accuracy {fmt(w['balanced_accuracy'])}, TPR "
              f"{fmt(w['true_positive_rate'])}, TNR {fmt(w['true_negative_rate'])}")
        print(f"median file: {m['object_id']} ({m['category']}): balanced accuracy "
              f"{fmt(m['balanced_accuracy'])}")
    sp = summary["speed"]
    print(f"\nspeed: {sp['grasps']} grasps in {sp['seconds']:.1f} s -> {sp['grasps_per_s']:.1f} "
          f"grasps/s ({sp['grasps_per_s_without_decomposition']:.1f} without building the "
          f"collision pieces)")
    if summary["errors"]:
        print(f"\n{len(summary['errors'])} file(s) raised and were skipped:")
        for e in summary["errors"]:
            print(f"  {e['object_id']}: {e['error']}")


# --- main -------------------------------------------------------------------------------------

def build_parser():
    from vsigd import command_line as cl

    p = cl.CommandParser("python -m vsigd.sim.flex_agreement", __doc__)
    p.add_argument("--data", required=True, help="a data_prep build of ACRONYM "
                   "(e.g. data/acronym_subset)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--splits", default="train,val,test", help="comma-separated (default: all)")
    p.add_argument("--categories", default=None,
                   help="comma-separated categories (default: all)")
    p.add_argument("--objects-file", default=None, help="only these ids (one a line: a "
                   "manifest id or a ShapeNetSem id)")
    p.add_argument("--limit", type=int | None, default=None,
                   help="only the first N files (sorted by id) after the other filters")
    p.add_argument("--grasps-per-file", type=int, default=60,
                   help="grasps drawn per file, half FleX successes and half failures")
    cl.add_run_options(p)
    cl.flag(p, "restart", False,
            "discard the journal of an earlier run in --out instead of resuming it")
    cl.add_sim_settings(p)
    return p


def run(args, argv) -> int:
    from tqdm.auto import tqdm

    from vsigd.command_line import given, sim_config
    from vsigd.data.shards import ShardReader, load_manifest

    config = sim_config(args)
    if args.grasps_per_file < 1:
        raise ValueError(f"--grasps-per-file: expected a positive number, got "
                         f"{args.grasps_per_file}")
    if args.workers < 1:
        raise ValueError(f"--workers: expected a positive number, got {args.workers}")
    if args.limit is not None and args.limit < 1:
        raise ValueError(f"--limit: expected a positive number, got {args.limit}")
    splits = [s.strip() for s in args.splits.split(",") if s.strip()]
    bad = [s for s in splits if s not in SPLITS]
    if bad or not splits:
        raise ValueError(f"--splits: {args.splits!r}; splits are {', '.join(SPLITS)}")
    data, out = Path(args.data), Path(args.out)
    manifest = load_manifest(data)
    categories = [c.strip() for c in args.categories.split(",")] if args.categories else None
    wanted = read_objects_file(args.objects_file) if args.objects_file else None
    objects = select_objects(manifest, splits, categories, wanted, args.limit)
    if not objects:
        raise ValueError(f"no usable object of {data} matches the selection")

    key = settings_key(data, args.grasps_per_file, args.seed, config)
    out.mkdir(parents=True, exist_ok=True)
    if args.restart and (out / JOURNAL).exists():
        (out / JOURNAL).unlink()
    journal = load_journal(out)
    if journal:
        earlier = json.loads((out / SETTINGS).read_text()) if (out / SETTINGS).exists() else None
        if earlier != key:
            raise ValueError(f"{out / JOURNAL} holds results of other settings "
                             f"({out / SETTINGS}); pass --restart or another --out")
    write_json_atomic(out / SETTINGS, key)

    reasons = PROTOCOL_REASONS[config.protocol]
    todo = [o for o in objects if o[0] not in journal or journal[o[0]]["error"]]
    reused = len(objects) - len(todo)
    print(f"{data}: {len(objects)} grasp files ({', '.join(splits)}), {args.grasps_per_file} "
          f"grasps each, protocol {config.protocol}, {args.workers} worker(s)"
          + (f"; {reused} already in {out / JOURNAL}" if reused else ""))

    simulator = GraspSimulator(config)
    reader = ShardReader(data)
    done_now = 0
    bar = tqdm(todo, unit="file", desc="files", disable=not args.progress, dynamic_ncols=True)
    try:
        for oid, shard, split, category in bar:
            record = evaluate_object(reader, oid, shard, split, category, simulator,
                                     args.grasps_per_file, args.seed, args.workers)
            append_journal(out, record)
            journal[oid] = record
            done_now += 1
            if record["error"]:
                tqdm.write(f"{oid}: {record['error']} (skipped)")
            else:
                bar.set_postfix_str(f"{category} bal.acc {record['balanced_accuracy']:.2f}")
    finally:
        bar.close()
        reader.close()

    records = [journal[o[0]] for o in objects]
    done = [r for r in records if not r["error"]]
    failed = [r for r in records if r["error"]]
    settings = {
        "data": str(data), "splits": splits, "categories": categories,
        "objects_file": args.objects_file, "limit": args.limit,
        "grasps_per_file": args.grasps_per_file, "seed": args.seed, "workers": args.workers,
        "protocol": config.protocol, "overrides": given(args.get("sim")),
        "sim_config": config.to_dict(),
        "command_line": shlex.join(["python", "-m", "vsigd.sim.flex_agreement", *argv]),
        "files": len(objects), "simulated_in_this_run": done_now, "reused": reused,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "python": platform.python_version(),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
    }
    summary = summarize(done, failed, settings)
    write_csv(out / "per_object.csv", records, reasons)
    write_json_atomic(out / "summary.json", json_safe(summary))
    if done:
        print_tables(summary)
        plot(out / "agreement_vs_mass.png", done,
             f"simulator ({config.protocol}) vs FleX: {len(done)} files of {data.name}, "
             f"{args.grasps_per_file} balanced grasps each")
    else:
        print(f"every one of the {len(failed)} files raised:", file=sys.stderr)
        for r in failed[:10]:
            print(f"  {r['object_id']}: {r['error']}", file=sys.stderr)
    print(f"\nwrote {out}/per_object.csv, summary.json"
          + (", agreement_vs_mass.png" if done else "") + f" (journal: {JOURNAL})")
    return 0 if done else 1


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse(argv)
        return run(args, argv)
    except (ValueError, FileNotFoundError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

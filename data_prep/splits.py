"""Train / val / test by object, seeded; whole categories can be held out into test.

The unit of a split is a *group*: the files that show one shape (ACRONYM's two scales of one
ShapeNetSem id) always share a split, so a test object is never a resized training object.
Groups are ordered per category (stratified), so each split keeps the categories' proportions.
"""

from __future__ import annotations

from collections import defaultdict

from vsigd.data.seeding import rng_for


def _count(fraction: float, n: int) -> int:
    """round(fraction * n), but at least one group when the fraction asks for any and there
    are three groups or more (so a small dataset still gets a val and a test object)."""
    k = int(round(fraction * n))
    return max(k, 1) if fraction > 0 and n >= 3 else k


def assign_splits(specs, cfg) -> dict[str, str]:
    """{object_id: split} for all objects of the build (the same for every slice of it)."""
    held = set(cfg.splits.holdout_categories)
    split = {s.object_id: s.split for s in specs if s.split is not None}
    split.update({s.object_id: "test" for s in specs if s.split is None and s.category in held})
    groups: dict[tuple[str, str], list[str]] = defaultdict(list)
    for s in specs:
        if s.object_id not in split:
            groups[(s.category, s.group or s.object_id)].append(s.object_id)
    # stratified order: each category's groups shuffled, then all interleaved by their rank's
    # fraction within the category, so the first k groups hold each category in proportion
    by_category: dict[str, list[str]] = defaultdict(list)
    for category, name in sorted(groups):
        by_category[category].append(name)
    keyed = []
    for category, names in by_category.items():
        order = rng_for(cfg.seed, "splits", category).permutation(len(names))
        keyed += [((rank + 0.5) / len(names), category, names[i]) for rank, i in enumerate(order)]
    keyed.sort()
    n_test, n_val = _count(cfg.splits.test, len(keyed)), _count(cfg.splits.val, len(keyed))
    for rank, (_, category, name) in enumerate(keyed):
        which = "test" if rank < n_test else "val" if rank < n_test + n_val else "train"
        split.update({oid: which for oid in groups[(category, name)]})
    return split

"""How grasps are drawn, as one object: from the command line and the Python API to the sampler.

    settings = generator.settings.override({"gropt.enabled": True, "sampler.prune_sigma": 0.16})
    grasps, scores = generator.generate(points, num=100, settings=settings)

``GraspSettings`` holds the sampler's (vsigd.sampling.langevin.LangevinConfig), the
selection's (vsigd.sampling.selection.SelectionConfig) and GrOpt's settings
(vsigd.sampling.gropt.GrOptConfig, whose ``enabled`` says whether it refines), and how a grasp
critic is used. A trained GraspEBM carries its own (``GraspEBMTask.settings``, from its
training config); ``override`` changes single settings by dotted name, the names the commands
take as ``key=value`` (``gropt.gamma_pinch=50``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from vsigd.sampling.gropt import GrOptConfig
from vsigd.sampling.langevin import LangevinConfig
from vsigd.sampling.selection import SelectionConfig

# the critic's -log P(success), times this, joins the noise-free steps' cost when a critic is
# given: chosen on the ACRONYM validation split, then confirmed on the test split (docs/journal,
# "The critic in the noise-free steps")
CRITIC_GUIDANCE = 5.0

# the groups of GraspSettings that are settings dataclasses, by name
GROUPS = {"sampler": LangevinConfig, "selection": SelectionConfig, "gropt": GrOptConfig}


@dataclass(frozen=True)
class GraspSettings:
    sampler: LangevinConfig = field(default_factory=LangevinConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    gropt: GrOptConfig = field(default_factory=GrOptConfig)
    # with a grasp critic: rank the candidates by it (False: by energy, the critic unused)
    use_critic: bool = True
    # with a critic: its -log P(success) x this joins the noise-free steps' cost (0: it only ranks)
    critic_guidance: float = CRITIC_GUIDANCE
    # an object on a support plane (a table) drawn on another side than it is seen (upside
    # down, tipped onto an axis: vsigd.sampling.resting_side) where a pilot draw's energy is
    # lower there by more than ``resting_side_margin``, for a model trained on upright objects
    # turned about the vertical. Off: on the ACRONYM validation split's table tops it held 1.8
    # points more (0.339 -> 0.357) for about half again the sampling time, on test 0.2 more
    # (docs/journal, "The side an object rests on"). The margin, 4.5, chosen on validation:
    # lying bottles and mugs gain 1-13 by their side, upright ones lose up to 4.2 by the wrong one
    resting_side_search: bool = False
    resting_side_margin: float = 4.5

    def __post_init__(self):
        if self.critic_guidance < 0:
            raise ValueError(f"critic_guidance must be >= 0, got {self.critic_guidance}")
        if not self.resting_side_margin >= 0:
            raise ValueError(f"resting_side_margin must be >= 0 (an energy difference), got "
                             f"{self.resting_side_margin!r}")

    def override(self, changes: dict | None) -> GraspSettings:
        """These settings with ``changes`` applied: {"group.name": value} for a setting of a
        group (``sampler``, ``selection``, ``gropt``), {"name": value} for a top-level one,
        {"group": {"name": value}}, or {"group": <its whole config>}. An unknown name is a
        ValueError that lists the known ones."""
        if not changes:
            return self
        nested: dict[str, dict] = {}
        top = {}
        for key, value in changes.items():
            group, _, name = key.partition(".")
            if group in GROUPS and name:
                nested.setdefault(group, {})[name] = value
            elif group in GROUPS and isinstance(value, dict):
                nested.setdefault(group, {}).update(value)
            elif group in GROUPS and not isinstance(value, GROUPS[group]):
                raise ValueError(f"grasp settings: {key} must be a {GROUPS[group].__name__} or "
                                 f"a dict of its settings, got {value!r}")
            else:  # a top-level setting, or a whole group's settings
                top[key] = value
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(top) - known)
        if unknown:
            raise ValueError(f"grasp settings: unknown setting(s) {unknown}; the settings are "
                             f"{sorted(known - set(GROUPS))} and those of the groups "
                             f"{sorted(GROUPS)} (e.g. gropt.gamma_pinch)")
        for group, values in nested.items():
            top[group] = override_dataclass(top.get(group, getattr(self, group)), values, group)
        return dataclasses.replace(self, **top)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def override_dataclass(config, changes: dict, name: str):
    """``config`` (a settings dataclass) with ``changes`` {field: value}, or a ValueError that
    names the unknown fields and the known ones."""
    known = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise ValueError(f"{name}: unknown setting(s) {unknown}; its settings are "
                         f"{sorted(known)}")
    return dataclasses.replace(config, **changes)


@dataclass
class GraspRequest:
    """What grasps are sampled for: B clouds ((P_b, 3) metres, each in its own frame), how many
    each, drawn how (``settings``), and what else is known of the clouds (vsigd.sampling.
    grasp_sampler.sample_grasps says what each does)."""

    clouds: list
    num: int
    settings: GraspSettings = field(default_factory=GraspSettings)
    seed: int = 0
    viewpoints: list | None = None  # per cloud, the camera centre of a single view, or None
    collision_clouds: list | None = None  # per cloud, what the selection checks instead of it
    # per cloud, the plane it stands on (a table) as (normal (3,), offset) in its frame, the
    # object on the positive side of ``x @ normal + offset``, or None
    support_planes: list | None = None
    # per cloud, other objects' points beside it (M, 3) in its frame, which no grasp may enclose
    # or hit (a scene), or None
    obstacle_clouds: list | None = None
    initial: object = None  # (B, M, 4, 4) T_obj_grasp to start from instead of the prior
    progress: bool = False  # the sampler's progress bar

"""The command line every ``python -m vsigd`` command shares with training: a YAML ``--config``
plus dotted ``key=value`` overrides (``gropt.gamma_pinch=50``, ``num_points=[128,1024]``),
``--print_config`` for the resolved settings, and the resolved config saved beside the outputs.

    python -m vsigd evaluate --config configs/eval/acronym_test.yaml --ckpt runs/.../last.ckpt \\
        sampler.prune_sigma=0.16 --print_config

A command is a jsonargparse parser (the library LightningCLI parses training with): each option
is also a key of its YAML, and nested settings (the sampler's, the selection's, GrOpt's, the
simulator's) are groups whose keys are the fields of their dataclass, each left out unless
given: "the checkpoint's" (or the simulator's). The option groups several commands take are
defined here once.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import re
import sys
import typing
from pathlib import Path

from jsonargparse import ActionConfigFile, ActionYesNo, ArgumentParser, Namespace

from vsigd.utils.files import write_text_atomic

CONFIG_NAME = "config.yaml"  # the resolved config written beside a command's outputs

_DOTLIST = re.compile(r"^[A-Za-z_][\w.]*=")

# the syntaxes of earlier releases, refused with the form that replaces them
OLD_FORMS = {
    "--set": "sim.NAME=VALUE (one per setting), or a sim: section in a --config file",
    "--sim-set": "sim.NAME=VALUE (one per setting), or a sim: section in a --config file",
    "--gropt-settings": "gropt.NAME=VALUE (one per setting), or a gropt: section in --config",
    "--selection-settings": "selection.NAME=VALUE (one per setting), or a selection: section "
                            "in --config",
    "--oversample": "selection.oversample=N (and selection.view_oversample=null for single "
                    "views too, as --oversample did)",
    "--max-oversample": "selection.max_oversample=N",
    "--critic-gate": "selection.critic_gate=F",
    "--protocol": "sim.protocol=lift (or shake)",
    "--num": "--num-grasps N",
}


# everyday spellings of settings: --gropt switches GrOpt on (GrOpt's settings are the gropt group,
# so that "gropt" means one thing in a config file, the API and the command line)
SHORTHANDS = {"--gropt": "--gropt.enabled=true", "--no-gropt": "--gropt.enabled=false"}


def as_option(arg: str, dashes: bool = True) -> str:
    """``gropt.gamma_pinch=50`` -> ``--gropt.gamma_pinch=50``, ``num_grasps=50`` ->
    ``--num-grasps=50``: a config key given as ``key=value``, in the form of its option; with
    ``dashes`` a top-level key's option spells its underscores as dashes (these commands'
    options; LightningCLI's keep them: ``run_dir=x`` -> ``--run_dir=x``)."""
    if not _DOTLIST.match(arg):
        return arg
    key, value = arg.split("=", 1)
    return f"--{key.replace('_', '-') if dashes and '.' not in key else key}={value}"


def refuse_old_forms(argv: list[str]) -> None:
    """A ValueError naming the new form for an option of an earlier syntax (``--sampler
    a=b,c=d``, ``--set k=v``, ...)."""
    for i, arg in enumerate(argv):
        flag = arg.split("=", 1)[0]
        if flag in OLD_FORMS:
            raise ValueError(f"{flag} is gone: write {OLD_FORMS[flag]}")
        if flag == "--sampler":
            value = arg.split("=", 1)[1] if "=" in arg else (argv[i + 1] if i + 1 < len(argv)
                                                             else "")
            example = " ".join(f"sampler.{kv}" for kv in value.split(",") if kv) or \
                "sampler.NAME=VALUE"
            raise ValueError(f"--sampler KEY=VALUE,... is gone: write {example} (one per "
                             "setting), or a sampler: section in a --config file")


class CommandParser(ArgumentParser):
    """A command's parser: ``--config`` first, then the command's options, then the groups."""

    def __init__(self, prog: str, description: str | None = None):
        # no abbreviations: a typo (sampler.prune_sigm) is named, not expanded
        super().__init__(prog=prog, description=description, default_env=False,
                         exit_on_error=False, allow_abbrev=False)
        self.add_argument("--config", action=ActionConfigFile,
                          help="a YAML file of these options (the keys without the leading --, "
                               "nested groups as sections); options after it override it")

    def parse(self, argv=None) -> Namespace:
        """Parse a command line (``key=value`` items as ``--key=value``), refusing an earlier
        release's syntax with the new form. Raises ValueError on a bad option."""
        argv = list(sys.argv[1:] if argv is None else argv)
        refuse_old_forms(argv)
        argv = [SHORTHANDS.get(a, a) for a in argv]
        try:
            return self.parse_args(self._as_options(argv))
        except Exception as e:  # jsonargparse's ArgumentError and its kin: a message to print
            if isinstance(e, SystemExit):
                raise
            raise ValueError(self._with_suggestions(str(e).strip())) from None

    def _as_options(self, argv: list[str]) -> list[str]:
        """``key=value`` items as ``--key=value``, except where one is the value of the option
        before it (``--ckpt a=runs/a.ckpt``)."""
        takes_value = {s for a in self._actions for s in a.option_strings
                       if a.nargs not in (0, "?")}
        out = []
        for i, arg in enumerate(argv):
            is_value = i > 0 and argv[i - 1] in takes_value
            out.append(arg if is_value else as_option(arg))
        return out

    def _with_suggestions(self, message: str) -> str:
        """An "unrecognized arguments" message with the nearest known option of each."""
        if "unrecognized arguments" not in message:
            return message
        known = [s for a in self._actions for s in a.option_strings if s.startswith("--")]
        hints = []
        for word in message.split(":", 1)[1].split():
            name = word.split("=", 1)[0]
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.75)
            if close:
                hints.append(f"{name}: did you mean {close[0].lstrip('-')!r}?")
        return "; ".join([message, *hints])


def flag(parser, name: str, default: bool, help: str) -> None:
    """A yes/no option: ``--name`` and ``--no-name`` (key ``name`` in a config)."""
    parser.add_argument(f"--{name}", action=ActionYesNo(no_prefix="no-"), default=default,
                        help=help)


def _optional(tp):
    return tp if type(None) in typing.get_args(tp) else tp | None


def add_overrides(parser, name: str, cls, title: str, description: str,
                  base: str = "the checkpoint's") -> None:
    """A group ``name.FIELD`` per field of the dataclass ``cls``, each absent unless given (then
    whoever applies them keeps its own default; ``null`` is a value, e.g.
    ``selection.view_oversample=null``)."""
    group = parser.add_argument_group(title, description=description)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        group.add_argument(f"--{name}.{f.name}", type=_optional(hints[f.name]),
                           default=argparse.SUPPRESS,
                           help=f"(default: {base}; the dataclass's {_field_default(f)})")


def _field_default(f) -> str:
    if f.default is not dataclasses.MISSING:
        return repr(f.default)
    if f.default_factory is not dataclasses.MISSING:
        return repr(f.default_factory())
    return "required"


def dotlist(items: list[str]) -> dict:
    """{"sampler.prune_sigma": 0.16} from ["sampler.prune_sigma=0.16"] (values read as YAML),
    for scripts that take settings as ``key=value`` without a parser of their own."""
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not _DOTLIST.match(item):
            raise ValueError(f"{item!r}: expected KEY=VALUE, e.g. sampler.prune_sigma=0.16")
        out[key] = yaml.safe_load(value)
    return out


def given(group: Namespace | None) -> dict:
    """The settings of an override group that were given, as a dict."""
    return {} if group is None else dict(vars(group))


def int_list(value) -> list[int]:
    """Cloud sizes from ``128,1024``, ``[128, 1024]`` or ``none`` (no fixed size: []), or a
    ValueError that says what was expected."""
    if isinstance(value, str):
        if value.strip().lower() in ("none", "[]", ""):
            return []
        value = [v for v in value.strip("[]").split(",") if v.strip()]
    try:
        values = [int(v) for v in (value if isinstance(value, list | tuple) else [value])]
    except (TypeError, ValueError):
        raise ValueError(f"num_points: expected comma-separated integers (128,1024) or none, "
                         f"got {value!r}") from None
    if any(v <= 0 for v in values):
        raise ValueError(f"num_points: expected positive integers, got {value!r}")
    return values


def save_config(parser: ArgumentParser, cfg: Namespace, path) -> Path:
    """The resolved config ``cfg`` written to ``path`` (atomically; a command's output folder's
    CONFIG_NAME, or beside its output file): rerun it with ``--config``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, parser.dump(_without_config(cfg), skip_none=False))
    return path


def _without_config(cfg: Namespace) -> Namespace:
    cfg = cfg.clone()
    if "config" in cfg:
        del cfg["config"]
    return cfg


# --- option groups shared by several commands --------------------------------------------------

def add_generator_options(parser, gropt_help: str) -> None:
    """The networks of grasp inference: --ckpt, --gripper-sdf (and --gropt), --critic, --device."""
    parser.add_argument("--ckpt", required=True, help="a GraspEBM checkpoint (stage grasp_ebm)")
    parser.add_argument("--gripper-sdf", default=None,
                        help="a GripperSDF checkpoint (stage gripper_sdf), for GrOpt; --gropt "
                             f"(gropt.enabled=true): {gropt_help}")
    parser.add_argument("--critic", default=None,
                        help="a GraspCritic checkpoint (stage grasp_critic): its predicted "
                             "success ranks the candidates")
    add_device(parser)


def add_device(parser) -> None:
    parser.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")


def add_pointcloud(parser, required: bool, what: str) -> None:
    """--pointcloud: a cloud file in metres; ``what``: what the command does with it."""
    parser.add_argument("--pointcloud", required=required, default=None,
                        help=f"points in metres: .npy, .npz, .ply, .xyz or .pcd; {what}")


def add_sampling_settings(parser) -> None:
    """The expert settings of grasp sampling, over the checkpoint's: sampler.*, selection.*,
    gropt.* (vsigd.sampling.settings.GraspSettings), critic_guidance and the resting side's."""
    from vsigd.sampling.gropt import GrOptConfig
    from vsigd.sampling.langevin import LangevinConfig
    from vsigd.sampling.selection import SelectionConfig

    add_overrides(parser, "sampler", LangevinConfig, "sampler settings",
                  "annealed Langevin (vsigd.sampling.langevin.LangevinConfig), over the "
                  "checkpoint's, e.g. sampler.prune_sigma=0.16")
    add_overrides(parser, "selection", SelectionConfig, "selection settings",
                  "what the cloud rules out (vsigd.sampling.selection.SelectionConfig), over "
                  "the checkpoint's, e.g. selection.oversample=2")
    add_overrides(parser, "gropt", GrOptConfig, "GrOpt settings",
                  "the collision and pinch costs (vsigd.sampling.gropt.GrOptConfig), over the "
                  "checkpoint's, e.g. gropt.gamma_pinch=50; --gropt is gropt.enabled=true")
    critic = parser.add_argument_group("critic settings")
    critic.add_argument("--critic-guidance", type=float | None, default=None,
                        help="with --critic: its -log P(success) x this joins the noise-free "
                             "steps' cost (default: vsigd.sampling.settings.CRITIC_GUIDANCE; "
                             "0: it only ranks)")
    table = parser.add_argument_group("table settings")
    table.add_argument("--resting-side-search", type=bool | None, default=None,
                       help="an object on a table drawn on the side the model knows best "
                            "(vsigd.sampling.resting_side; default: false)")
    table.add_argument("--resting-side-margin", type=float | None, default=None,
                       help="the pilot energy another side must beat the side as seen by "
                            "(default: vsigd.sampling.settings.GraspSettings)")


def gropt_enabled(cfg: Namespace) -> bool:
    """Whether a parsed command line asks for GrOpt (--gropt, gropt.enabled=true)."""
    return bool(given(cfg.get("gropt")).get("enabled", False))


def sampling_overrides(cfg: Namespace) -> dict:
    """The GraspSettings overrides of a parsed command line, in GraspSettings.override's form."""
    changes = {f"{group}.{k}": v for group in ("sampler", "selection", "gropt")
               for k, v in given(cfg.get(group)).items()}
    for name in ("critic_guidance", "resting_side_search", "resting_side_margin"):
        if cfg.get(name) is not None:
            changes[name] = cfg.get(name)
    return changes


def add_sim_settings(parser) -> None:
    """The simulator's settings over its defaults: sim.* (vsigd.sim.config.SimConfig)."""
    from vsigd.sim.config import SimConfig

    add_overrides(parser, "sim", SimConfig, "simulator settings",
                  "the grasp simulator (vsigd.sim.config.SimConfig) over its defaults, e.g. "
                  "sim.protocol=lift or sim.shake_cycles=1", base="the simulator's")


def sim_config(cfg: Namespace):
    """The SimConfig of a parsed command line's sim.* settings."""
    from vsigd.sim.config import SimConfig

    return SimConfig.from_any(given(cfg.get("sim")))


def add_object_physics(parser, default: str) -> None:
    """The simulated object's --mass (kg) and --friction; ``default`` says where they come from
    when not given."""
    parser.add_argument("--mass", type=float | None, default=None,
                        help=f"kg, of the simulated object (default: {default})")
    parser.add_argument("--friction", type=float | None, default=None,
                        help=f"of the simulated object (default: {default})")


def add_dataset_options(parser, split: str) -> None:
    """The objects a command works through: --data, --split (default ``split``), --limit."""
    parser.add_argument("--data", required=True,
                        help="dataset folder from `python -m data_prep build`")
    parser.add_argument("--split", default=split, choices=("train", "val", "test"))
    # a plain int (None when not given): the argparse commands share this group too
    parser.add_argument("--limit", type=int, default=None,
                        help="only the first N objects of the split")


def add_run_options(parser, seed: bool = True, workers: bool = True,
                    progress: bool = True) -> None:
    """--seed, --workers, --progress / --no-progress."""
    if seed:
        parser.add_argument("--seed", type=int, default=0, help="the seed of every draw")
    if workers:
        parser.add_argument("--workers", type=int, default=1,
                            help="simulator worker processes")
    if progress:
        flag(parser, "progress", True, "progress bars on long work")

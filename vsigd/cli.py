"""Entry point of ``python -m vsigd``.

Lightning subcommands (``fit``, ``validate``, ``test``, ``predict``) go to LightningCLI; the
others (``simulate``, ``reconstruct``, ``grasp``, ``evaluate``, ``evaluate-shapes``,
``label-grasps``, ``demo``, ``view``) are plain argparse programs in ``vsigd.commands``.
``main(args)`` takes an argument list so tests drive the real CLI.
Lightning commands also take bare ``key=value`` overrides (``trainer.max_epochs=5``), like
``python -m data_prep build``.
"""

from __future__ import annotations

import importlib
import re
import sys

COMMANDS = {
    "simulate": "vsigd.commands.simulate",
    "reconstruct": "vsigd.commands.reconstruct",
    "grasp": "vsigd.commands.grasp",
    "evaluate": "vsigd.commands.evaluate",
    "evaluate-shapes": "vsigd.commands.evaluate_shapes",
    "label-grasps": "vsigd.commands.label_grasps",
    "demo": "vsigd.commands.demo",
    "view": "vsigd.commands.view",
}
LIGHTNING_COMMANDS = ("fit", "validate", "test", "predict")

USAGE = f"""usage: python -m vsigd <command> [options]

commands:
  {", ".join(LIGHTNING_COMMANDS)}   train / evaluate a stage: --config configs/<stage>.yaml
  {", ".join(COMMANDS)}
run `python -m vsigd <command> --help` for a command's options"""


_DOTLIST = re.compile(r"^[A-Za-z_][\w.]*=")


def as_option(arg: str) -> str:
    """``trainer.max_epochs=5`` -> ``--trainer.max_epochs=5``: the dotlist overrides every
    vsigd and data_prep command takes, in the form LightningCLI parses."""
    return f"--{arg}" if _DOTLIST.match(arg) else arg


def main(args=None) -> int:
    from_command_line = args is None
    args = list(sys.argv[1:] if args is None else args)
    if not args or args[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if args else 2
    command = args[0]
    if command in COMMANDS:
        return int(importlib.import_module(COMMANDS[command]).main(args[1:]) or 0)
    if command in LIGHTNING_COMMANDS:
        from vsigd.lightning_cli import lightning_main

        dotlist = [as_option(a) for a in args]
        lightning_main(None if from_command_line and dotlist == args else dotlist)
        return 0
    print(f"unknown command {command!r}\n\n{USAGE}", file=sys.stderr)
    return 2

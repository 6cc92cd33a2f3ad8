"""Entry point of ``python -m vsigd``.

Lightning subcommands (``fit``, ``validate``, ``test``, ``predict``) go to LightningCLI; the
others (``simulate``, ``reconstruct``, ``grasp``, ``evaluate``, ``evaluate-shapes``,
``evaluate-scenes``, ``label-grasps``, ``demo``, ``view``) are programs in ``vsigd.commands``.
``main(args)`` takes an argument list so tests drive the real CLI.
Every command takes ``--config file.yaml`` and bare ``key=value`` overrides
(``trainer.max_epochs=5``, ``gropt.gamma_pinch=50``), like ``python -m data_prep build``
(vsigd.command_line).
"""

from __future__ import annotations

import importlib
import sys

from vsigd.command_line import as_option

COMMANDS = {
    "simulate": "vsigd.commands.simulate",
    "reconstruct": "vsigd.commands.reconstruct",
    "grasp": "vsigd.commands.grasp",
    "evaluate": "vsigd.commands.evaluate",
    "evaluate-shapes": "vsigd.commands.evaluate_shapes",
    "evaluate-scenes": "vsigd.commands.evaluate_scenes",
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

        dotlist = [as_option(a, dashes=False) for a in args]
        lightning_main(None if from_command_line and dotlist == args else dotlist)
        return 0
    print(f"unknown command {command!r}\n\n{USAGE}", file=sys.stderr)
    return 2

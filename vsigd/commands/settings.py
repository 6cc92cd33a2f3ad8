"""Command-line settings given as KEY=VALUE lists (``--sampler``, ``--gropt-settings``): parsed
here, checked by the config they override (a typo is named there)."""

from __future__ import annotations

import argparse


def key_value_settings(text: str) -> dict:
    """``a=1,b=0.5,c=false,d=none,e=decoded`` -> {"a": 1, "b": 0.5, "c": False, "d": None,
    "e": "decoded"} (numbers as int or float, true / false as booleans, none / null as None: a
    setting switched off, a word as a name: one of a setting's choices, checked by its
    config)."""
    out = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE pairs, got {item!r}")
        if value.lower() in ("true", "false"):
            out[key] = value.lower() == "true"
            continue
        if value.lower() in ("none", "null"):
            out[key] = None
            continue
        if value.isidentifier():
            out[key] = value
            continue
        try:
            out[key] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key}: expected a number, true/false, none or a "
                                             f"name, got {value!r}") from None
    return out

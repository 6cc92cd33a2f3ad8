"""The command line of ``python -m data_prep {build,inspect,index}`` (the work is in the modules).

    python -m data_prep build --config configs/data/demo.yaml --out data/demo --workers 2
    python -m data_prep build --config configs/data/acronym.yaml --out data/acronym \\
        source.root=/data/acronym --shard-index 3 --num-shards 64
    python -m data_prep index data/acronym
    python -m data_prep inspect data/demo
"""

from __future__ import annotations

import argparse
import sys

from omegaconf import OmegaConf


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m data_prep", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build shards and manifest from a config")
    b.add_argument("--config", required=True, help="configs/data/<name>.yaml")
    b.add_argument("--out", required=True, help="dataset folder to write (resumed if present)")
    b.add_argument("overrides", nargs="*", help="key=value config overrides")
    b.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    b.add_argument("--shard-index", type=int, default=0, help="slice to build (default 0)")
    b.add_argument("--num-shards", type=int, default=1,
                   help="number of slices the shards are spread over (default 1: all)")
    b.add_argument("--strict", action="store_true", help="a failed object fails the run")
    b.add_argument("--print-config", action="store_true", help="print the resolved config, exit")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    i = sub.add_parser("inspect", help="validate a dataset and report its splits")
    i.add_argument("out")
    x = sub.add_parser("index", help="merge the slice manifests of a sliced build")
    x.add_argument("out")
    x.add_argument("--no-verify", action="store_true", help="skip recomputing shard checksums")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from data_prep.build import BuildError, BuildOptions, build, summary
    from data_prep.config import ConfigError, load_config
    from vsigd.data.manifest import ManifestError, merge_slices

    try:
        if args.command == "build":
            cfg = load_config(args.config, args.overrides)
            if args.print_config:
                print(OmegaConf.to_yaml(cfg), end="")
                return 0
            opts = BuildOptions(workers=args.workers, shard_index=args.shard_index,
                                num_shards=args.num_shards, strict=args.strict,
                                progress=not args.no_progress)
            doc = build(cfg, args.out, opts)
            print(summary(doc))
            ok = any(r["status"] == "ok" for r in doc["objects"].values())
            return 0 if ok or not doc["objects"] else 1
        if args.command == "inspect":
            from data_prep.inspection import report

            text, valid = report(args.out)
            print(text)
            return 0 if valid else 1
        manifest = merge_slices(args.out, verify=not args.no_verify)
        n_ok = sum(r["status"] == "ok" for r in manifest["objects"].values())
        print(f"{args.out}: manifest.json with {len(manifest['objects'])} objects ({n_ok} ok) "
              f"in {len(manifest['shards'])} shards")
        return 0
    except (ConfigError, BuildError, ManifestError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

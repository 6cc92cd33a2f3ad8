"""``python -m vsigd view``: look at the grasps of ``python -m vsigd grasp`` in a browser.

    python -m vsigd view grasps.npz --pointcloud scan.ply [--mesh object.obj] \\
        [--out grasps.html] [--render grasps.png] [--top 20] [--open]

Writes a self-contained 3D page (one HTML file, no network: open it from disk; drag to turn,
wheel to zoom, hover a hand for its number and score) and, with ``--render``, a PNG of three
views. Grasps are coloured by simulated outcome when the file holds ``success`` (``grasp
--mesh``), else by energy, best first. The cloud is ``--pointcloud``, else the file's
``points``. Without ``--out`` and ``--render`` the page goes beside the file (grasps.html).
"""

from __future__ import annotations

import sys
from pathlib import Path

from vsigd import command_line as cl
from vsigd.plots.grasp_files import write_views


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd view", __doc__)
    p.add_argument("grasps", help="a .npz written by python -m vsigd grasp")
    cl.add_pointcloud(p, required=False,
                      what="the cloud the grasps were made for (default: the file's 'points')")
    p.add_argument("--mesh", default=None, help="the object's mesh, drawn under the grasps")
    p.add_argument("--out", default=None, help="HTML page to write (default: beside the .npz)")
    p.add_argument("--render", default=None, help="also (or only) a PNG of three views")
    p.add_argument("--top", type=int, default=None,
                   help="show only the first K grasps of the file (its best)")
    cl.flag(p, "open", False, "open the page in the web browser")
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse(argv)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    html = args.out
    if html is None and args.render is None:
        html = Path(args.grasps).with_suffix(".html")
    try:
        written = write_views(args.grasps, args.pointcloud, args.mesh, html, args.render,
                              args.top)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    if args.open and html:
        import webbrowser

        webbrowser.open(Path(html).resolve().as_uri())
    return 0

"""The report's front page, ``index.html``: the summary table, the figures, and a 3D page per
drawn object (``objects/<object>_<method>_<setting>.html``, grasps green held, red lost), all
linked by relative path so the folder opens from disk wherever it is moved.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

import numpy as np

from vsigd.utils.files import write_text_atomic

# (heading, summary group key, format) of the summary table, as the terminal table has them
TABLE_COLUMNS = [("method", "method", "{}"), ("cloud", "label", "{}"),
                 ("objects", "objects", "{}"), ("SR", "sr_mean", "{:.3f}"),
                 ("SR std", "sr_std", "{:.3f}"), ("EMD", "emd_mean", "{:.3f}"),
                 ("EMD self", "emd_self_mean", "{:.3f}"), ("EMD sym", "emd_sym_mean", "{:.3f}"),
                 ("fail mm", "fail_mm_median", "{:.1f}"),
                 ("fail deg", "fail_deg_median", "{:.1f}"),
                 ("s/set", "seconds_median", "{:.2f}")]
FIGURE_CAPTIONS = {"boxplot": "SR and EMD per method over objects",
                   "sparsity": "SR and EMD against the number of points",
                   "partial": "full clouds against single-view partial clouds"}

_STYLE = """
  body { font: 14px sans-serif; margin: 20px; color: #222; max-width: 1400px; }
  table { border-collapse: collapse; margin: 8px 0 16px; }
  th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
  th:first-child, td:first-child, td.text { text-align: left; }
  tr:nth-child(even) td { background: #f6f6f6; }
  figure { display: inline-block; margin: 0 16px 16px 0; vertical-align: top; }
  figure img { max-width: 100%; border: 1px solid #ddd; }
  figcaption { font-size: 12px; color: #555; }
  .missing { color: #666; }
"""


def slug(text: str) -> str:
    """A file-name-safe form of ``text``: runs of anything but letters, digits, '.', '_' and
    '-' become one '-'."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", str(text)).strip("-") or "x"


def _cell(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return html.escape(fmt.format(value))


def _failures(counts: dict) -> str:
    """The group's lost grasps by the simulator's reason, most common first."""
    lost = sorted(((n, k) for k, n in (counts or {}).items() if k != "success" and n),
                  reverse=True)
    return html.escape(", ".join(f"{k} {n}" for n, k in lost)) or "-"


def write_object_pages(out_dir, panels: dict) -> list[dict]:
    """A 3D page per panel of ``panels`` ({method: [panel]}) under ``out_dir/objects``; returns
    one entry per page: object, method, cloud setting, SR, grasps and ``href`` (relative)."""
    from vsigd.plots.grasp_page import write_grasp_page
    from vsigd.plots.grasp_scene import GraspScene

    pages = []
    for method, items in (panels or {}).items():
        for i, panel in enumerate(items):
            object_id = panel.get("object_id", f"object{i}")
            setting = panel.get("setting", "")
            cloud = panel.get("cloud")
            success = np.asarray(panel["success"], dtype=bool)
            scene = GraspScene(np.zeros((0, 3)) if cloud is None else cloud, panel["grasps"],
                               success=success if len(success) else None,
                               reason=panel.get("reason"), mesh=panel.get("mesh"),
                               title=f"{object_id} - {method} - {setting}")
            href = f"objects/{slug(object_id)}_{slug(method)}_{slug(setting)}.html"
            write_grasp_page(Path(out_dir) / href, scene, shared_script=True)
            pages.append({"object_id": object_id, "method": method, "setting": setting,
                          "sr": float(success.mean()) if len(success) else float("nan"),
                          "grasps": len(scene.grasps), "href": href})
    return pages


def index_html(summary: dict, pages: list[dict]) -> str:
    config = summary.get("config", {})
    head = "".join(f"<th>{h}</th>" for h, _, _ in TABLE_COLUMNS) + "<th>lost by reason</th>"
    rows = "\n".join("<tr>" + "".join(
        f"<td{' class=text' if k in ('method', 'label') else ''}>{_cell(g.get(k), fmt)}</td>"
        for _, k, fmt in TABLE_COLUMNS) + f"<td class=text>{_failures(g.get('failures'))}</td>"
        "</tr>" for g in summary["groups"])
    missing = "".join(f"<li>{html.escape(name)}: not evaluated ({html.escape(str(why))})</li>"
                      for name, why in summary.get("methods_missing", {}).items())
    missing += "".join(f"<li>object {html.escape(s['object_id'])} skipped: "
                       f"{html.escape(s['problem'])}</li>"
                       for s in summary.get("skipped_objects", []))
    figures = []
    for name, path in summary.get("figures", {}).items():
        caption = FIGURE_CAPTIONS.get(name) or (
            f"grasps of {name[len('grasps_'):]} (green held, red lost)"
            if name.startswith("grasps_") else name)
        src = html.escape(Path(path).name)
        figures.append(f'<figure><a href="{src}"><img src="{src}" alt="{html.escape(name)}">'
                       f"</a><figcaption>{html.escape(caption)}</figcaption></figure>")
    object_rows = "\n".join(
        f'<tr><td>{html.escape(p["object_id"])}</td><td class=text>{html.escape(p["method"])}'
        f'</td><td class=text>{html.escape(p["setting"])}</td><td>{_cell(p["sr"], "{:.2f}")}'
        f'</td><td>{p["grasps"]}</td><td class=text><a href="{html.escape(p["href"])}">3D view'
        "</a></td></tr>" for p in pages)
    about = (f"{summary.get('objects', 0)} objects of {html.escape(str(config.get('data', '?')))}"
             f" (split {html.escape(str(config.get('split', '?')))}), "
             f"{html.escape(str(config.get('num_grasps', '?')))} grasps per object and cloud")
    objects_section = (
        "<h2>Grasps in 3D</h2>\n<p>Each page opens from disk: drag to turn, wheel to zoom, "
        "hover a hand for its outcome.</p>\n<table><tr><th>object</th><th>method</th>"
        f"<th>cloud</th><th>SR</th><th>grasps</th><th></th></tr>\n{object_rows}\n</table>"
        if pages else "")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>Evaluation report</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>Evaluation report</h1>
<p>{about}. Files: <a href="per_object.csv">per_object.csv</a>,
<a href="summary.json">summary.json</a>.</p>
<h2>Summary</h2>
<table><tr>{head}</tr>
{rows}
</table>
<ul class="missing">{missing}</ul>
<h2>Figures</h2>
{"".join(figures)}
{objects_section}
</body>
</html>
"""


def write_index(out_dir, summary: dict, panels: dict | None = None) -> Path:
    """Write the object pages and ``out_dir/index.html``; returns the index's path."""
    pages = write_object_pages(out_dir, panels)
    return write_text_atomic(Path(out_dir) / "index.html", index_html(summary, pages))

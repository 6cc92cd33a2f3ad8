"""A self-contained 3D page of a GraspScene: one HTML file, no network, opens from disk.

The scene goes into the page as JSON (``<script id="scene" type="application/json">``, with
``grasps`` the number of grasps drawn, also on ``<body data-grasps>``); a small plain
JavaScript viewer draws it on a 2D canvas with its own perspective projection: drag to turn,
wheel to zoom, double-click to reset, hover a hand or a row of the list for its number, score
and outcome, click to keep it highlighted.
"""

from __future__ import annotations

import html
import json

import numpy as np
from matplotlib import colors as mcolors

from vsigd.plots.grasp_scene import GraspScene
from vsigd.plots.grasps import MARKER_SEGMENTS, gripper_segments
from vsigd.plots.mesh_display import coarsened_faces
from vsigd.utils.files import atomic_path

MAX_POINTS = 3000  # cloud points on the page: a shape reads fine and the page stays ~100 kB
MAX_FACES = 2000  # mesh triangles: the canvas sorts and fills every one on each redraw
DECIMALS = 4  # 0.1 mm: finer than any depth camera, and short numbers keep the page small


def _rounded(a) -> list:
    return np.round(np.asarray(a, dtype=np.float64), DECIMALS).tolist()


def _finite_or_none(x):
    return float(x) if x is not None and np.isfinite(x) else None


def _mesh_data(mesh, max_faces: int):
    if mesh is None or len(mesh.faces) == 0:
        return None
    vertices, faces = coarsened_faces(mesh.vertices, mesh.faces, max_faces)
    return {"vertices": _rounded(vertices), "faces": np.asarray(faces).tolist()}


def scene_data(scene: GraspScene, max_points: int = MAX_POINTS,
               max_faces: int = MAX_FACES) -> dict:
    """The JSON the page embeds: cloud, mesh, each hand's marker segments (object frame) with
    its colour, number, score and outcome, the legend, and the view's centre and radius."""
    points = scene.sample_points(max_points)
    n = len(scene.grasps)
    segments = gripper_segments(scene.grasps).reshape(n, len(MARKER_SEGMENTS), 2, 3)
    colours = scene.colours()
    hands = []
    for i in range(n):
        hands.append({
            "index": int(scene.indices[i]),
            "segments": _rounded(segments[i]),
            "colour": mcolors.to_hex(colours[i]),
            "score": None if scene.scores is None else _finite_or_none(scene.scores[i]),
            "success": None if scene.success is None else bool(scene.success[i]),
            "reason": None if scene.reason is None else str(scene.reason[i]),
        })
    mesh = _mesh_data(scene.mesh, max_faces)
    extent = [points, segments.reshape(-1, 3)]
    if mesh is not None:
        extent.append(np.asarray(mesh["vertices"]))
    extent = np.concatenate(extent)
    if len(extent):
        lo, hi = extent.min(0), extent.max(0)
        centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    else:
        centre, radius = np.zeros(3), 0.1
    return {"title": scene.title, "grasps": len(hands), "colour_by": scene.colour_by,
            "score_name": scene.score_name, "legend": scene.legend(),
            "centre": _rounded(centre), "radius": round(radius, DECIMALS),
            "points": _rounded(points), "mesh": mesh, "hands": hands}


def page_html(scene: GraspScene, max_points: int = MAX_POINTS, max_faces: int = MAX_FACES) -> str:
    data = scene_data(scene, max_points, max_faces)
    # "</" inside the JSON would end the script element early; "<\/" is the same JSON string
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return (_TEMPLATE.replace("__TITLE__", html.escape(scene.title))
            .replace("__GRASPS__", str(data["grasps"]))
            .replace("__SCENE__", payload)
            .replace("__VIEWER__", _VIEWER))


def write_grasp_page(path, scene: GraspScene, max_points: int = MAX_POINTS,
                     max_faces: int = MAX_FACES):
    """Write the page of ``scene`` to ``path`` (atomically); returns the path."""
    text = page_html(scene, max_points, max_faces)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>__TITLE__</title>
<style>
  body { margin: 0; display: flex; height: 100vh; font: 13px sans-serif; color: #222; }
  #side { width: 290px; padding: 10px; overflow-y: auto; border-right: 1px solid #ccc;
          box-sizing: border-box; }
  #side h1 { font-size: 15px; margin: 0 0 8px; word-break: break-all; }
  #view { flex: 1; min-width: 0; cursor: grab; background: #fff; }
  .swatch { display: inline-block; width: 12px; height: 12px; margin-right: 5px;
            vertical-align: middle; border-radius: 2px; }
  #scale { height: 12px; border-radius: 2px; }
  .scale-labels { display: flex; justify-content: space-between; font-size: 11px; }
  #list { padding-left: 0; list-style: none; margin: 8px 0; }
  #list li { padding: 2px 4px; cursor: pointer; white-space: nowrap; font-family: monospace; }
  #list li.on { background: #e4e9f5; }
  .hint { color: #666; font-size: 11px; }
  #tip { position: fixed; pointer-events: none; background: #222; color: #fff;
         padding: 3px 6px; border-radius: 3px; font: 12px monospace; display: none; }
</style>
</head>
<body data-grasps="__GRASPS__">
<div id="side">
  <h1 id="title"></h1>
  <div id="count"></div>
  <div id="legend"></div>
  <p>
    <label><input type="checkbox" id="show-points" checked> points</label>
    <label><input type="checkbox" id="show-mesh" checked> mesh</label>
  </p>
  <p class="hint">drag: turn &middot; wheel: zoom &middot; double-click: reset view<br>
    hover a hand or a row for its score; click to keep it highlighted</p>
  <ol id="list"></ol>
</div>
<canvas id="view"></canvas>
<div id="tip"></div>
<script id="scene" type="application/json">__SCENE__</script>
<script>
__VIEWER__
</script>
</body>
</html>
"""

_VIEWER = r"""
"use strict";
const scene = JSON.parse(document.getElementById("scene").textContent);
const canvas = document.getElementById("view");
const ctx = canvas.getContext("2d");
const tip = document.getElementById("tip");
const list = document.getElementById("list");
const DISTANCE = 4;  // camera distance in scene radii: a mild perspective, like a long lens
const HIT_PX = 6;  // how close (pixels) the mouse must come to a hand to pick it
const START = {yaw: -0.8, pitch: 0.45, zoom: 1};  // radians; the object frame's z is up
const view = Object.assign({}, START);
let hovered = -1, selected = -1, drag = null, screenHands = [];

function label(i) {
  const h = scene.hands[i];
  let text = "#" + h.index;
  if (h.score !== null) text += "  " + scene.score_name + " " + h.score.toPrecision(3);
  if (h.success !== null) {
    text += h.success ? "  held" : "  lost";
    if (!h.success && h.reason && h.reason !== "success") text += ": " + h.reason;
  }
  return text;
}

function toCamera(p) {
  // turn by yaw about the vertical (z), then tilt by pitch towards looking down
  const x = p[0] - scene.centre[0], y = p[1] - scene.centre[1], z = p[2] - scene.centre[2];
  const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw);
  const cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const right = cy * x - sy * y, ahead = sy * x + cy * y;
  return [right, cp * z + sp * ahead, cp * ahead - sp * z];  // right, up, away from the eye
}

function projector() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  const focal = view.zoom * 0.45 * Math.min(w, h) * DISTANCE;
  return function (p) {
    const c = toCamera(p);
    const k = focal / Math.max(DISTANCE * scene.radius + c[2], 0.05 * scene.radius);
    return [w / 2 + k * c[0], h / 2 - k * c[1], c[2]];
  };
}

function drawMesh(project) {
  const v = scene.mesh.vertices.map(project), cam = scene.mesh.vertices.map(toCamera);
  const order = scene.mesh.faces.map(function (f, i) {
    return [cam[f[0]][2] + cam[f[1]][2] + cam[f[2]][2], i];
  }).sort(function (a, b) { return b[0] - a[0]; });  // far faces first
  for (const [, i] of order) {
    const [a, b, c] = scene.mesh.faces[i];
    const u = [0, 1, 2].map(function (k) { return cam[b][k] - cam[a][k]; });
    const w = [0, 1, 2].map(function (k) { return cam[c][k] - cam[a][k]; });
    const n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]];
    const facing = Math.abs(n[2]) / (Math.hypot(n[0], n[1], n[2]) || 1);
    const g = Math.round(150 + 80 * facing);  // faces turned to the eye are lighter
    ctx.fillStyle = "rgba(" + g + "," + g + "," + (g + 10) + ",0.55)";
    ctx.beginPath();
    ctx.moveTo(v[a][0], v[a][1]);
    ctx.lineTo(v[b][0], v[b][1]);
    ctx.lineTo(v[c][0], v[c][1]);
    ctx.fill();
  }
}

function strokeHand(i, width, colour) {
  ctx.lineWidth = width;
  ctx.strokeStyle = colour;
  ctx.beginPath();
  for (const [a, b] of screenHands[i]) {
    ctx.moveTo(a[0], a[1]);
    ctx.lineTo(b[0], b[1]);
  }
  ctx.stroke();
}

function draw() {
  const dpr = window.devicePixelRatio || 1;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, canvas.clientWidth, canvas.clientHeight);
  const project = projector();
  if (scene.mesh && document.getElementById("show-mesh").checked) drawMesh(project);
  if (document.getElementById("show-points").checked) {
    ctx.fillStyle = "#666";
    for (const p of scene.points) {
      const s = project(p);
      ctx.fillRect(s[0] - 1, s[1] - 1, 2, 2);
    }
  }
  screenHands = scene.hands.map(function (h) {
    return h.segments.map(function (seg) { return [project(seg[0]), project(seg[1])]; });
  });
  ctx.lineCap = "round";
  scene.hands.forEach(function (h, i) { strokeHand(i, 1.5, h.colour); });
  for (const i of [selected, hovered]) {
    if (i < 0) continue;
    strokeHand(i, 5, "#000");
    strokeHand(i, 2.5, scene.hands[i].colour);
  }
  Array.from(list.children).forEach(function (li, i) {
    li.className = (i === hovered || i === selected) ? "on" : "";
  });
}

function resize() {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(canvas.clientWidth * dpr);
  canvas.height = Math.round(canvas.clientHeight * dpr);
  draw();
}

function segmentDistance(p, a, b) {
  const dx = b[0] - a[0], dy = b[1] - a[1];
  const t = Math.max(0, Math.min(1, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy)
                                  / (dx * dx + dy * dy || 1)));
  return Math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
}

function handAt(x, y) {
  let best = -1, bestDistance = HIT_PX;
  screenHands.forEach(function (segments, i) {
    for (const [a, b] of segments) {
      const d = segmentDistance([x, y], a, b);
      if (d < bestDistance) { best = i; bestDistance = d; }
    }
  });
  return best;
}

function showTip(i, x, y) {
  if (i < 0) { tip.style.display = "none"; return; }
  tip.textContent = label(i);
  tip.style.left = (x + 12) + "px";
  tip.style.top = (y + 12) + "px";
  tip.style.display = "block";
}

function buildSide() {
  document.getElementById("title").textContent = scene.title;
  document.getElementById("count").textContent = scene.grasps + " grasps, coloured by "
    + (scene.colour_by === "outcome" ? "simulated outcome" : scene.colour_by === "score"
       ? scene.score_name + " (best first)" : "nothing known");
  const legend = document.getElementById("legend");
  if (scene.legend.kind === "scale") {
    const bar = document.createElement("div");
    bar.id = "scale";
    bar.style.background = "linear-gradient(to right, " + scene.legend.stops.join(", ") + ")";
    const labels = document.createElement("div");
    labels.className = "scale-labels";
    for (const text of [scene.legend.low, scene.legend.high]) {
      const span = document.createElement("span");
      span.textContent = text;
      labels.appendChild(span);
    }
    legend.append(bar, labels);
  } else {
    for (const entry of scene.legend.entries) {
      const row = document.createElement("div");
      const swatch = document.createElement("span");
      swatch.className = "swatch";
      swatch.style.background = entry.colour;
      row.append(swatch, entry.label);
      legend.appendChild(row);
    }
  }
  if (!scene.mesh) document.getElementById("show-mesh").disabled = true;
  scene.hands.forEach(function (h, i) {
    const li = document.createElement("li");
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = h.colour;
    li.append(swatch, label(i));
    li.addEventListener("mouseenter", function () { hovered = i; draw(); });
    li.addEventListener("mouseleave", function () { hovered = -1; draw(); });
    li.addEventListener("click", function () { selected = selected === i ? -1 : i; draw(); });
    list.appendChild(li);
  });
}

canvas.addEventListener("mousedown", function (e) {
  drag = {x: e.clientX, y: e.clientY, yaw: view.yaw, pitch: view.pitch, moved: false};
  canvas.style.cursor = "grabbing";
});
window.addEventListener("mouseup", function (e) {
  if (drag && !drag.moved && e.target === canvas) {
    const r = canvas.getBoundingClientRect();
    const i = handAt(e.clientX - r.left, e.clientY - r.top);
    selected = selected === i ? -1 : i;
    draw();
  }
  drag = null;
  canvas.style.cursor = "grab";
});
canvas.addEventListener("mousemove", function (e) {
  const r = canvas.getBoundingClientRect();
  if (drag) {
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.moved = drag.moved || Math.abs(dx) + Math.abs(dy) > 2;
    view.yaw = drag.yaw + 0.01 * dx;
    view.pitch = Math.max(-1.55, Math.min(1.55, drag.pitch + 0.01 * dy));
    showTip(-1);
    draw();
    return;
  }
  const i = handAt(e.clientX - r.left, e.clientY - r.top);
  if (i !== hovered) {
    hovered = i;
    draw();
    if (i >= 0) list.children[i].scrollIntoView({block: "nearest"});
  }
  showTip(i, e.clientX, e.clientY);
});
canvas.addEventListener("mouseleave", function () { hovered = -1; showTip(-1); draw(); });
canvas.addEventListener("wheel", function (e) {
  e.preventDefault();
  view.zoom = Math.max(0.2, Math.min(30, view.zoom * Math.exp(-0.001 * e.deltaY)));
  draw();
}, {passive: false});
canvas.addEventListener("dblclick", function () { Object.assign(view, START); draw(); });
for (const id of ["show-points", "show-mesh"]) {
  document.getElementById(id).addEventListener("change", draw);
}
window.addEventListener("resize", resize);
buildSide();
resize();
"""

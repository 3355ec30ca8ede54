"""A self-contained HTML viewer of detected symmetries: :func:`write_viewer`.

One file, ``index.html``, opens in any browser with WebGL, offline: the mesh (or
point cloud) and the colour class of every face (point) per symmetry are inlined
as base64 in a JSON block, and a small hand-written WebGL 1 viewer draws them
(drag rotates, the wheel zooms, double-click resets the view; one radio toggle
per symmetry chooses whose region colours are shown, with its legend). Nothing is
fetched at view time and no third-party code is included.

The colours are those of :func:`partsym.report.preview.class_palette`, shaded as
in :mod:`partsym.report.render` (flat, two-sided Lambert, light from the upper
left), so a region keeps its hue in the viewer. Meshes above ``max_faces`` faces
are decimated for the viewer only (:func:`cluster_decimate`: vertex clustering on
a grid, each kept face keeping its own label), which bounds the file to about
``max_faces * (24 + 1.4 * K)`` bytes for ``K`` symmetries (base64 of float32
positions, uint32 faces and a uint8 class per face and symmetry: about 5 MB for
the default 200,000 faces and a few symmetries).
"""

from __future__ import annotations

import base64
import html
import json
import os
from collections.abc import Sequence

import numpy as np

from partsym.report.preview import class_palette, colour_classes, legend_entries
from partsym.report.render import AMBIENT, DIFFUSE, LIGHT

__all__ = ["MAX_FACES", "MAX_POINTS", "PANEL_PX", "cluster_decimate", "write_viewer"]

#: Faces beyond this are decimated for the viewer (the other outputs keep all).
MAX_FACES = 200_000
#: Points beyond this are subsampled evenly for the viewer (point-file input).
MAX_POINTS = 200_000
#: Width in CSS pixels of the side panel (title, toggles, legend) left of the canvas.
PANEL_PX = 250


def cluster_decimate(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decimate a mesh to at most ``max_faces`` faces by vertex clustering.

    Vertices are snapped to a grid (each cell's vertices replaced by their mean);
    faces that collapse, and repeats of a face, are dropped. The cell is widened
    until few enough faces remain. Crude next to quadric decimation, but it needs
    nothing beyond NumPy, and every kept face is one of the input's, so it keeps
    its labels.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    max_faces : int

    Returns
    -------
    vertices : (v', 3) float64
    faces : (f', 3) int64
        ``f' <= max_faces``.
    kept : (f',) int64
        Input face of each output face.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) <= max_faces:
        return vertices, faces, np.arange(len(faces))
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # A grid of cell h leaves about area / h^2 cells on the surface, two faces each.
    cell = float(np.sqrt(2.0 * area.sum() / max_faces)) or 1e-9
    origin = vertices.min(axis=0)
    for _ in range(30):
        keys = np.floor((vertices - origin) / cell).astype(np.int64)
        _, cluster = np.unique(keys, axis=0, return_inverse=True)
        cluster = cluster.reshape(-1)
        mapped = cluster[faces]
        alive = (
            (mapped[:, 0] != mapped[:, 1])
            & (mapped[:, 1] != mapped[:, 2])
            & (mapped[:, 0] != mapped[:, 2])
        )
        candidates = np.flatnonzero(alive)
        _, first = np.unique(np.sort(mapped[candidates], axis=1), axis=0, return_index=True)
        kept = candidates[np.sort(first)]
        if len(kept) <= max_faces:
            break
        cell *= max(1.05, float(np.sqrt(len(kept) / max_faces)))
    n_clusters = int(cluster.max()) + 1
    counts = np.bincount(cluster, minlength=n_clusters).astype(np.float64)
    merged = (
        np.stack(
            [np.bincount(cluster, weights=vertices[:, k], minlength=n_clusters) for k in range(3)],
            axis=1,
        )
        / counts[:, None]
    )
    used, compact = np.unique(mapped[kept], return_inverse=True)
    return merged[used], compact.reshape(-1, 3).astype(np.int64), kept


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def write_viewer(
    path: str | os.PathLike,
    vertices: np.ndarray,
    faces: np.ndarray | None,
    labels: np.ndarray,
    detected: np.ndarray | None = None,
    *,
    n_regions: Sequence[int] | None = None,
    titles: Sequence[str] | None = None,
    title: str = "partsym",
    max_faces: int = MAX_FACES,
    max_points: int = MAX_POINTS,
) -> None:
    """Write the viewer of one shape and its symmetries as one HTML file.

    Parameters
    ----------
    path : path
    vertices : (v, 3) float
        Mesh vertices, or the points of a point cloud (any units, y up).
    faces : (f, 3) int or None
        None for a point cloud: the points are drawn, coloured per point.
    labels : (K, f) int or (K, v) int
        Region of each face (each point when ``faces`` is None) per symmetry,
        ``-1`` outside. K may be 0.
    detected : same shape as labels, bool, optional
        Detected (dark) vs only grown (light), see
        :func:`partsym.report.preview.colour_classes`.
    n_regions : sequence of int, optional
        Regions per symmetry (default: the largest label + 1). For a mesh the
        legend lists those holding a face of the mesh drawn (after decimation);
        for points, all of them.
    titles : sequence of str, optional
        One per symmetry (the toggle's text).
    title : str
        The page title (e.g. the input's name).
    max_faces, max_points : int
        Decimation caps (:func:`cluster_decimate`; an even subsample of points).
    """
    from partsym.io.store import atomic_path

    vertices = np.asarray(vertices, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not len(vertices):
        raise ValueError(f"vertices must be a non-empty (v, 3) array, got {vertices.shape}")
    is_mesh = faces is not None
    n_items = len(faces) if faces is not None else len(vertices)
    labels = np.asarray(labels, dtype=np.int64).reshape(-1, n_items)
    if detected is not None:
        detected = np.asarray(detected, dtype=bool).reshape(labels.shape)
    note = ""
    if is_mesh:
        faces = np.asarray(faces, dtype=np.int64)
        vertices, faces, keep = cluster_decimate(vertices, faces, max_faces)
        if len(keep) < n_items:
            note = f"decimated for viewing: {len(keep)} of {n_items} faces"
    else:
        keep = np.arange(n_items)
        if n_items > max_points:
            keep = np.linspace(0, n_items - 1, max_points).astype(np.int64)
            vertices = vertices[keep]
            note = f"subsampled for viewing: {len(keep)} of {n_items} points"
    labels = labels[:, keep]
    detected = None if detected is None else detected[:, keep]
    # The view is fitted to the unit ball about the bounding-box centre.
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    radius = float(np.linalg.norm(vertices - centre, axis=1).max()) or 1.0
    unit = "faces" if is_mesh else "points"
    symmetries = []
    for k in range(len(labels)):
        count = int(n_regions[k]) if n_regions is not None else int(labels[k].max()) + 1
        classes = colour_classes(labels[k], None if detected is None else detected[k])
        dtype = "<u1" if 1 + 2 * count <= 256 else "<u2"
        symmetries.append(
            {
                "title": titles[k] if titles else f"symmetry {k}",
                "classes": _b64(classes, dtype),
                "wide": dtype == "<u2",
                "palette": class_palette(count).tolist(),
                "legend": [
                    {"text": text, "colour": colour.tolist()}
                    for text, colour in legend_entries(
                        count, classes, max_regions=30, unit=unit, drop_empty=is_mesh
                    )
                ],
            }
        )
    data = {
        "title": title,
        "kind": "mesh" if is_mesh else "points",
        "positions": _b64((vertices - centre) / radius, "<f4"),
        "faces": _b64(faces, "<u4") if faces is not None else None,
        "count": int(len(faces) if faces is not None else len(vertices)),
        "symmetries": symmetries,
        "note": note,
        "shading": {"ambient": AMBIENT, "diffuse": DIFFUSE, "light": list(LIGHT)},
    }
    # "</" inside the JSON would end the script element early
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    page = _PAGE.replace("__TITLE__", html.escape(title)).replace("__DATA__", payload)
    page = page.replace("__PANEL__", str(PANEL_PX)).replace("__SCRIPT__", _SCRIPT)
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")


_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>__TITLE__ - partsym</title>
<style>
  html, body { margin: 0; height: 100%; overflow: hidden; background: #fff;
               font: 13px/1.35 system-ui, sans-serif; color: #222; }
  body { display: flex; }
  #panel { flex: 0 0 __PANEL__px; height: 100%; overflow: auto; box-sizing: border-box;
           padding: 8px 10px; border-right: 1px solid #ccc; background: #fafafa; }
  #panel h1 { font-size: 14px; margin: 0 0 6px; word-break: break-all; }
  #panel label { display: block; margin: 2px 0; cursor: pointer; }
  canvas { flex: 1 1 auto; min-width: 0; height: 100%; touch-action: none; cursor: grab; }
  .swatch { display: inline-block; width: 11px; height: 11px; margin-right: 6px;
            border: 1px solid #666; vertical-align: -1px; }
  .hint { color: #666; font-size: 11px; margin-top: 6px; }
  #legend { margin-top: 6px; border-top: 1px solid #ddd; padding-top: 6px; }
</style>
</head>
<body>
<div id="panel">
  <h1 id="title"></h1>
  <div id="toggles"></div>
  <div id="legend"></div>
  <div class="hint" id="note"></div>
  <div class="hint">drag: rotate &middot; wheel: zoom &middot; double-click: reset</div>
</div>
<canvas id="view"></canvas>
<script id="partsym-data" type="application/json">__DATA__</script>
<script>
__SCRIPT__
</script>
</body>
</html>
"""

# The viewer. WebGL 1 and plain ES2017, no libraries. Faces are expanded to
# three vertices each, so every face has its own (flat) normal and colour.
_SCRIPT = r"""
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("partsym-data").textContent);
  const $ = (id) => document.getElementById(id);
  function decode(b64) {
    const text = atob(b64), bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    return bytes.buffer;
  }
  const isMesh = data.kind === "mesh";
  const source = new Float32Array(decode(data.positions));
  const faces = isMesh ? new Uint32Array(decode(data.faces)) : null;
  const n = isMesh ? faces.length : source.length / 3;  // vertices drawn
  const position = isMesh ? new Float32Array(3 * n) : source;
  const normal = new Float32Array(3 * n);
  // Points are not lit; a unit normal still keeps normalize() in the shader finite.
  for (let i = 2; i < 3 * n; i += 3) normal[i] = 1;
  if (isMesh) {
    for (let f = 0; f < n / 3; f++) {
      const a = 3 * faces[3 * f], b = 3 * faces[3 * f + 1], c = 3 * faces[3 * f + 2];
      const u = [0, 1, 2].map((k) => source[b + k] - source[a + k]);
      const v = [0, 1, 2].map((k) => source[c + k] - source[a + k]);
      const m = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
      const len = Math.hypot(m[0], m[1], m[2]) || 1;
      [a, b, c].forEach((p, corner) => {
        for (let k = 0; k < 3; k++) {
          position[9 * f + 3 * corner + k] = source[p + k];
          normal[9 * f + 3 * corner + k] = m[k] / len;
        }
      });
    }
  }

  const canvas = $("view");
  const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) {
    $("note").textContent = "This browser has no WebGL: the viewer cannot draw.";
    return;
  }
  const shading = data.shading;
  const vertexShader = `
    attribute vec3 aPosition; attribute vec3 aNormal; attribute vec3 aColour;
    uniform mat4 uProjection; uniform mat4 uModelView; uniform float uLit; uniform float uPointSize;
    varying vec3 vColour;
    void main() {
      gl_Position = uProjection * uModelView * vec4(aPosition, 1.0);
      gl_PointSize = uPointSize;
      vec3 n = normalize((uModelView * vec4(aNormal, 0.0)).xyz);
      float lambert = abs(dot(n, vec3(${shading.light.map((v) => v.toFixed(4)).join(", ")})));
      vColour = aColour * mix(1.0, ${shading.ambient.toFixed(4)} + ${shading.diffuse.toFixed(4)} * lambert, uLit);
    }`;
  const fragmentShader = `
    precision mediump float; varying vec3 vColour;
    void main() { gl_FragColor = vec4(vColour, 1.0); }`;
  function compile(type, text) {
    const shader = gl.createShader(type);
    gl.shaderSource(shader, text);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(shader));
    return shader;
  }
  const program = gl.createProgram();
  gl.attachShader(program, compile(gl.VERTEX_SHADER, vertexShader));
  gl.attachShader(program, compile(gl.FRAGMENT_SHADER, fragmentShader));
  gl.linkProgram(program);
  gl.useProgram(program);
  function attribute(name, array, size, type, normalised) {
    const location = gl.getAttribLocation(program, name), buffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
    gl.bufferData(gl.ARRAY_BUFFER, array, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(location);
    gl.vertexAttribPointer(location, size, type, normalised, 0, 0);
    return buffer;
  }
  attribute("aPosition", position, 3, gl.FLOAT, false);
  attribute("aNormal", normal, 3, gl.FLOAT, false);
  const colour = new Uint8Array(3 * n);
  const colourBuffer = attribute("aColour", colour, 3, gl.UNSIGNED_BYTE, true);
  const uniform = (name) => gl.getUniformLocation(program, name);
  gl.uniform1f(uniform("uLit"), isMesh ? 1 : 0);
  gl.uniform1f(uniform("uPointSize"), 2 * (window.devicePixelRatio || 1));
  gl.enable(gl.DEPTH_TEST);
  gl.clearColor(1, 1, 1, 1);

  // Column-major 4x4 matrices, as WebGL takes them.
  function multiply(a, b) {
    const out = new Float32Array(16);
    for (let c = 0; c < 4; c++)
      for (let r = 0; r < 4; r++)
        for (let k = 0; k < 4; k++) out[4 * c + r] += a[4 * k + r] * b[4 * c + k];
    return out;
  }
  function rotation(axis, angle) {  // about x (0) or y (1)
    const c = Math.cos(angle), s = Math.sin(angle);
    return axis === 0
      ? new Float32Array([1, 0, 0, 0, 0, c, s, 0, 0, -s, c, 0, 0, 0, 0, 1])
      : new Float32Array([c, 0, -s, 0, 0, 1, 0, 0, s, 0, c, 0, 0, 0, 0, 1]);
  }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), d = near - far;
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / d, -1,
                             0, 0, (2 * far * near) / d, 0]);
  }
  const FOV = Math.PI / 6, HOME = { yaw: -0.61, pitch: 0.44, distance: 1.15 / Math.sin(FOV / 2) };
  const camera = Object.assign({}, HOME);

  function draw() {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.round(canvas.clientWidth * ratio), height = Math.round(canvas.clientHeight * ratio);
    if (canvas.width !== width || canvas.height !== height) { canvas.width = width; canvas.height = height; }
    gl.viewport(0, 0, width, height);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const move = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -camera.distance, 1]);
    const modelView = multiply(move, multiply(rotation(0, camera.pitch), rotation(1, camera.yaw)));
    const near = Math.max(camera.distance - 1.5, 0.01);
    gl.uniformMatrix4fv(uniform("uProjection"), false, perspective(FOV, width / height, near, camera.distance + 1.5));
    gl.uniformMatrix4fv(uniform("uModelView"), false, modelView);
    gl.drawArrays(isMesh ? gl.TRIANGLES : gl.POINTS, 0, n);
  }

  // Colours: one class per face (point) and symmetry, looked up in its palette.
  const grey = [205, 205, 205];
  function show(index) {
    const symmetry = data.symmetries[index];
    let classes = null;
    if (symmetry) {
      const buffer = decode(symmetry.classes);
      classes = symmetry.wide ? new Uint16Array(buffer) : new Uint8Array(buffer);
    }
    const perItem = isMesh ? 3 : 1;
    for (let i = 0; i < n; i++) {
      const rgb = classes ? symmetry.palette[classes[Math.floor(i / perItem)]] : grey;
      colour[3 * i] = rgb[0]; colour[3 * i + 1] = rgb[1]; colour[3 * i + 2] = rgb[2];
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, colourBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, colour, gl.STATIC_DRAW);
    const legend = $("legend");
    legend.replaceChildren();
    for (const entry of symmetry ? symmetry.legend : []) {
      const line = document.createElement("div"), swatch = document.createElement("span");
      swatch.className = "swatch";
      swatch.style.background = `rgb(${entry.colour.join(",")})`;
      line.append(swatch, entry.text);
      legend.append(line);
    }
    draw();
  }

  $("title").textContent = data.title;
  $("note").textContent = data.note;
  const choices = [...data.symmetries.map((s) => s.title), "none (grey)"];
  const wanted = /symmetry=(\d+)/.exec(location.hash);
  const initial = wanted && +wanted[1] < data.symmetries.length ? +wanted[1] : 0;
  choices.forEach((text, index) => {
    const label = document.createElement("label"), input = document.createElement("input");
    input.type = "radio";
    input.name = "symmetry";
    input.checked = index === (data.symmetries.length ? initial : 0);
    input.addEventListener("change", () => show(index));
    label.append(input, " ", text);
    $("toggles").append(label);
  });
  if (!data.symmetries.length) $("note").textContent = "no symmetry found " + data.note;

  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  for (const end of ["pointerup", "pointercancel"]) canvas.addEventListener(end, () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    camera.yaw += 0.01 * (e.clientX - drag[0]);
    camera.pitch = Math.max(-1.55, Math.min(1.55, camera.pitch + 0.01 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    camera.distance = Math.max(1.05, Math.min(40, camera.distance * Math.exp(0.001 * e.deltaY)));
    draw();
  }, { passive: false });
  canvas.addEventListener("dblclick", () => { Object.assign(camera, HOME); draw(); });
  window.addEventListener("resize", draw);
  show(data.symmetries.length ? initial : 0);
})();
"""

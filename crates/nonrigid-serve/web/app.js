// nonrigid serve: the page's logic (query upload, results, browsing by class, a WebGL viewer).
"use strict";
const $ = (id) => document.getElementById(id);
const PAGE = 24;
let browseOffset = 0;
let browseTotal = 0;

async function getJson(url) {
  const r = await fetch(url);
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || r.statusText);
  return body;
}

function card(hit, extra) {
  const li = document.createElement("li");
  li.dataset.id = hit.id;
  li.dataset.cls = hit.class ?? "";
  const img = document.createElement("img");
  img.src = hit.thumbnail;
  img.alt = hit.name;
  img.loading = "lazy";
  const name = document.createElement("div");
  name.className = "name";
  name.textContent = hit.name;
  const cls = document.createElement("div");
  cls.className = "cls";
  cls.textContent = hit.class ?? "(no class)";
  li.append(img, name, cls);
  if (extra) {
    const d = document.createElement("div");
    d.className = "dis";
    d.textContent = extra;
    li.append(d);
  }
  li.addEventListener("click", () => openViewer(hit.id, hit.name));
  return li;
}

function setStatus(text, error) {
  $("status").textContent = text;
  $("status").className = error ? "error" : "";
}

async function init() {
  const health = await getJson("/api/health");
  $("summary").textContent = `${health.shapes} shapes` + (health.source ? ` from ${health.source}` : "");
  if (health.track_report) $("report").hidden = false;
  const runs = await getJson("/api/runs");
  for (const r of runs.runs) {
    const o = document.createElement("option");
    o.value = r.name;
    o.textContent = r.name;
    if (r.name === runs.default) o.selected = true;
    $("run").append(o);
  }
  const classes = await getJson("/api/classes");
  const all = document.createElement("option");
  all.value = "";
  all.textContent = `all classes (${health.shapes})`;
  $("class").append(all);
  for (const c of classes.classes) {
    if (c.name === null) continue;
    const o = document.createElement("option");
    o.value = c.name;
    o.textContent = `${c.name} (${c.count})`;
    $("class").append(o);
  }
  $("class").addEventListener("change", () => { browseOffset = 0; browse(); });
  $("prev").addEventListener("click", () => { browseOffset = Math.max(0, browseOffset - PAGE); browse(); });
  $("next").addEventListener("click", () => { if (browseOffset + PAGE < browseTotal) { browseOffset += PAGE; browse(); } });
  browse();
}

async function browse() {
  const cls = $("class").value;
  const url = `/api/shapes?offset=${browseOffset}&limit=${PAGE}` + (cls ? `&class=${encodeURIComponent(cls)}` : "");
  const page = await getJson(url);
  browseTotal = page.total;
  $("browse").replaceChildren(...page.shapes.map((s) => card(s)));
  const last = Math.min(page.total, browseOffset + PAGE);
  $("page").textContent = `${page.total ? browseOffset + 1 : 0}-${last} of ${page.total}`;
}

async function query(file) {
  const ext = (file.name.toLowerCase().replace(/\.gz$/, "").split(".").pop()) || "";
  const params = new URLSearchParams({ run: $("run").value, top: $("top").value });
  if (["off", "obj", "ply", "stl"].includes(ext)) params.set("format", ext);
  setStatus(`describing ${file.name}...`);
  $("results").replaceChildren();
  try {
    const r = await fetch(`/api/query?${params}`, { method: "POST", body: file, headers: { "Content-Type": "application/octet-stream" } });
    const answer = await r.json();
    if (!r.ok) throw new Error(answer.error || r.statusText);
    const q = answer.query;
    $("query").hidden = false;
    if (q.thumbnail_png_base64) $("query-thumb").src = "data:image/png;base64," + q.thumbnail_png_base64;
    $("query-caption").textContent = `${file.name}: ${q.vertices} vertices, ${q.faces} faces`;
    const run = answer.runs[0];
    $("results").replaceChildren(...run.results.map((h) =>
      card(h, `#${h.rank}  ${h.dissimilarity === null ? "n/a" : Number(h.dissimilarity).toPrecision(4)}`)));
    setStatus(`${run.run}: ${run.results.length} results in ${answer.elapsed_ms.toFixed(0)} ms (describe ${run.describe_ms.toFixed(0)} ms, search ${run.search_ms.toFixed(1)} ms)`);
    document.body.dataset.state = "results";
  } catch (e) {
    setStatus(`${file.name}: ${e.message}`, true);
    document.body.dataset.state = "error";
  }
}

const drop = $("drop");
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  if (e.dataTransfer.files.length) query(e.dataTransfer.files[0]);
});
$("file").addEventListener("change", (e) => { if (e.target.files.length) query(e.target.files[0]); });

// ---- A small WebGL viewer: flat-shaded triangles, drag to rotate, wheel to zoom. ----
const viewer = { gl: null, program: null, count: 0, yaw: 0.6, pitch: 0.4, zoom: 1, buffers: [] };

const VS = `attribute vec3 p; attribute vec3 n; uniform mat4 m; uniform mat3 r; varying vec3 vn;
void main() { vn = r * n; gl_Position = m * vec4(p, 1.0); }`;
const FS = `precision mediump float; varying vec3 vn;
void main() { vec3 l = normalize(vec3(0.4, 0.6, 1.0)); float d = abs(dot(normalize(vn), l));
  gl_FragColor = vec4(vec3(0.25, 0.45, 0.7) * (0.25 + 0.75 * d), 1.0); }`;

function shader(gl, type, src) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}

function setupGl() {
  if (viewer.gl) return viewer.gl;
  const canvas = $("gl");
  const gl = canvas.getContext("webgl", { preserveDrawingBuffer: true });
  if (!gl) throw new Error("WebGL is not available in this browser");
  const prog = gl.createProgram();
  gl.attachShader(prog, shader(gl, gl.VERTEX_SHADER, VS));
  gl.attachShader(prog, shader(gl, gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  viewer.gl = gl;
  viewer.program = prog;
  let drag = null;
  canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    viewer.yaw += (e.clientX - drag[0]) * 0.01;
    viewer.pitch = Math.max(-1.55, Math.min(1.55, viewer.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    viewer.zoom = Math.max(0.2, Math.min(5, viewer.zoom * Math.exp(-e.deltaY * 0.001)));
    draw();
  }, { passive: false });
  return gl;
}

// Unindexed, centred and scaled to the unit ball, with one normal per face.
function upload(gl, mesh) {
  const P = mesh.positions, T = mesh.triangles;
  const nv = P.length / 3;
  const c = [0, 0, 0];
  for (let i = 0; i < nv; i++) for (let k = 0; k < 3; k++) c[k] += P[3 * i + k] / nv;
  let rad = 1e-12;
  for (let i = 0; i < nv; i++) {
    const dx = P[3 * i] - c[0], dy = P[3 * i + 1] - c[1], dz = P[3 * i + 2] - c[2];
    rad = Math.max(rad, Math.sqrt(dx * dx + dy * dy + dz * dz));
  }
  const pos = new Float32Array(T.length * 3), nor = new Float32Array(T.length * 3);
  for (let f = 0; f < T.length / 3; f++) {
    const v = [0, 1, 2].map((j) => [0, 1, 2].map((k) => (P[3 * T[3 * f + j] + k] - c[k]) / rad));
    const a = v[1].map((x, k) => x - v[0][k]), b = v[2].map((x, k) => x - v[0][k]);
    const n = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    for (let j = 0; j < 3; j++) for (let k = 0; k < 3; k++) {
      pos[9 * f + 3 * j + k] = v[j][k];
      nor[9 * f + 3 * j + k] = n[k];
    }
  }
  for (const b of viewer.buffers) gl.deleteBuffer(b);
  const bp = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, bp);
  gl.bufferData(gl.ARRAY_BUFFER, pos, gl.STATIC_DRAW);
  const bn = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, bn);
  gl.bufferData(gl.ARRAY_BUFFER, nor, gl.STATIC_DRAW);
  viewer.buffers = [bp, bn];
  viewer.count = T.length;
}

function draw() {
  const gl = viewer.gl;
  if (!gl || !viewer.count) return;
  const canvas = gl.canvas;
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(0.925, 0.937, 0.945, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  gl.useProgram(viewer.program);
  const cy = Math.cos(viewer.yaw), sy = Math.sin(viewer.yaw), cp = Math.cos(viewer.pitch), sp = Math.sin(viewer.pitch);
  // Rotation R = Rx(pitch) * Ry(yaw), column-major.
  const r = [cy, sp * sy, -cp * sy, 0, cp, sp, sy, -sp * cy, cp * cy];
  const s = 0.9 * viewer.zoom, aspect = canvas.width / canvas.height;
  // Orthographic: x scaled by s / aspect, y by s, z by -0.5 s (depth in [-1, 1] for the unit ball).
  const m = [r[0] * s / aspect, r[1] * s, -r[2] * s * 0.5, 0, r[3] * s / aspect, r[4] * s, -r[5] * s * 0.5, 0,
    r[6] * s / aspect, r[7] * s, -r[8] * s * 0.5, 0, 0, 0, 0, 1];
  gl.uniformMatrix4fv(gl.getUniformLocation(viewer.program, "m"), false, new Float32Array(m));
  gl.uniformMatrix3fv(gl.getUniformLocation(viewer.program, "r"), false, new Float32Array(r));
  const attr = (name, buf) => {
    const loc = gl.getAttribLocation(viewer.program, name);
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  };
  attr("p", viewer.buffers[0]);
  attr("n", viewer.buffers[1]);
  gl.drawArrays(gl.TRIANGLES, 0, viewer.count);
}

async function openViewer(id, name) {
  $("viewer").hidden = false;
  $("viewer-title").textContent = `${name}: loading...`;
  document.body.dataset.viewer = "loading";
  try {
    const gl = setupGl();
    const mesh = await getJson(`/api/shapes/${id}/mesh`);
    upload(gl, mesh);
    draw();
    $("viewer-title").textContent = `${name}: ${mesh.vertices} vertices, ${mesh.faces} faces`;
    document.body.dataset.viewer = "shown";
  } catch (e) {
    $("viewer-title").textContent = `${name}: ${e.message}`;
    document.body.dataset.viewer = "error";
  }
}
$("viewer-close").addEventListener("click", () => { $("viewer").hidden = true; });

init().catch((e) => setStatus(e.message, true));

// fapstream view: draws the face the stream makes (hand-written WebGL, vertex positions
// pushed by the server over a WebSocket), the links' counters, the head's channels and the
// FAP curves, and sends the control port's commands. No build step: served as is.
"use strict";

const HISTORY_S = 8;        // seconds of plots kept
const MAGIC = 0x31565346;   // "FSV1" little endian
const ABSENT = -2147483648; // a FAP the frame does not set
const FAP_COUNT = 68;

const state = {
  mesh: null,
  positions: null,   // Float32Array 3N, the newest frame
  dirty: false,
  view: "front",
  points: true,
  fapHistory: [],    // {t, v: Int32Array(68)}
  chanHistory: [],   // {t, commanded: [], actual: []}
  chanNames: [],
  framesIn: 0,
  draws: 0,
  lastRateAt: performance.now(),
  status: null,
  gl: null,
};

const $ = (id) => document.getElementById(id);

// ---- WebGL -----------------------------------------------------------------------------

const VERTEX_SHADER = `
attribute vec3 pos;
attribute vec3 nrm;
attribute vec3 col;
uniform mat3 rot;
uniform vec3 centre;
uniform float scale;
uniform float psize;
varying vec3 vcol;
varying float vlight;
void main() {
  vec3 p = rot * (pos - centre) * scale;
  gl_Position = vec4(p.x, p.y, -p.z * 0.5, 1.0);
  vec3 n = rot * nrm;
  float len = length(n);
  float l = len > 0.0 ? abs(dot(n / len, normalize(vec3(0.35, 0.45, 1.0)))) : 1.0;
  vcol = col;
  vlight = 0.3 + 0.7 * l;
  gl_PointSize = psize;
}`;

const FRAGMENT_SHADER = `
precision mediump float;
uniform vec4 tint;
varying vec3 vcol;
varying float vlight;
void main() {
  gl_FragColor = tint.a > 0.0 ? tint : vec4(vcol * vlight, 1.0);
}`;

function compile(gl, type, source) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
    throw new Error("shader: " + gl.getShaderInfoLog(s));
  }
  return s;
}

function setupGl(canvas, mesh) {
  const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) {
    return null;
  }
  const prog = gl.createProgram();
  gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VERTEX_SHADER));
  gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT_SHADER));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) {
    throw new Error("program: " + gl.getProgramInfoLog(prog));
  }
  gl.useProgram(prog);
  const n = mesh.vertices;
  const big = n > 65535;
  if (big && !gl.getExtension("OES_element_index_uint")) {
    throw new Error("the mesh has more than 65535 vertices and WebGL lacks 32-bit indices");
  }
  const IndexArray = big ? Uint32Array : Uint16Array;
  const buffers = {
    pos: gl.createBuffer(),
    nrm: gl.createBuffer(),
    col: gl.createBuffer(),
    tri: gl.createBuffer(),
    pts: gl.createBuffer(),
  };
  const colours = new Float32Array(mesh.colours.length);
  for (let i = 0; i < colours.length; i++) colours[i] = mesh.colours[i] / 255;
  gl.bindBuffer(gl.ARRAY_BUFFER, buffers.col);
  gl.bufferData(gl.ARRAY_BUFFER, colours, gl.STATIC_DRAW);
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, buffers.tri);
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new IndexArray(mesh.triangles), gl.STATIC_DRAW);
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, buffers.pts);
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new IndexArray(mesh.features.map((f) => f[1])), gl.STATIC_DRAW);
  const loc = (name) => gl.getAttribLocation(prog, name);
  const uni = (name) => gl.getUniformLocation(prog, name);
  // Centre and size from the neutral face.
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < 3; k++) {
      const x = mesh.neutral[3 * i + k];
      if (x < lo[k]) lo[k] = x;
      if (x > hi[k]) hi[k] = x;
    }
  }
  const centre = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
  const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  return {
    gl, prog, buffers, n, big,
    attrs: { pos: loc("pos"), nrm: loc("nrm"), col: loc("col") },
    unis: { rot: uni("rot"), centre: uni("centre"), scale: uni("scale"), psize: uni("psize"), tint: uni("tint") },
    centre, scale: 1.8 / size,
    normals: new Float32Array(3 * n),
    triangles: mesh.triangles.length / 3,
  };
}

// World -> camera rotation (rows are the camera axes), column-major for WebGL.
function rotation(view) {
  if (view === "front") {
    return new Float32Array([1, 0, 0, 0, 1, 0, 0, 0, 1]);
  }
  const b = (-35 * Math.PI) / 180, a = (8 * Math.PI) / 180;
  const [sb, cb, sa, ca] = [Math.sin(b), Math.cos(b), Math.sin(a), Math.cos(a)];
  const yaw = [[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]];
  const pitch = [[1, 0, 0], [0, ca, -sa], [0, sa, ca]];
  const r = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
  for (let i = 0; i < 3; i++)
    for (let j = 0; j < 3; j++)
      for (let k = 0; k < 3; k++) r[i][j] += pitch[i][k] * yaw[k][j];
  return new Float32Array([r[0][0], r[1][0], r[2][0], r[0][1], r[1][1], r[2][1], r[0][2], r[1][2], r[2][2]]);
}

function computeNormals(g, p, tri) {
  const nr = g.normals;
  nr.fill(0);
  for (let t = 0; t < tri.length; t += 3) {
    const a = 3 * tri[t], b = 3 * tri[t + 1], c = 3 * tri[t + 2];
    const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
    const vx = p[c] - p[a], vy = p[c + 1] - p[a + 1], vz = p[c + 2] - p[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    for (const i of [a, b, c]) {
      nr[i] += nx; nr[i + 1] += ny; nr[i + 2] += nz;
    }
  }
}

function attribute(gl, buffer, location, data, usage) {
  gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
  if (data) gl.bufferData(gl.ARRAY_BUFFER, data, usage);
  gl.enableVertexAttribArray(location);
  gl.vertexAttribPointer(location, 3, gl.FLOAT, false, 0, 0);
}

function drawFace(g) {
  const gl = g.gl;
  const p = state.positions || new Float32Array(state.mesh.neutral);
  computeNormals(g, p, state.mesh.triangles);
  gl.viewport(0, 0, gl.canvas.width, gl.canvas.height);
  gl.clearColor(0.063, 0.071, 0.078, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  attribute(gl, g.buffers.pos, g.attrs.pos, p, gl.DYNAMIC_DRAW);
  attribute(gl, g.buffers.nrm, g.attrs.nrm, g.normals, gl.DYNAMIC_DRAW);
  attribute(gl, g.buffers.col, g.attrs.col, null, 0);
  gl.uniformMatrix3fv(g.unis.rot, false, rotation(state.view));
  gl.uniform3fv(g.unis.centre, g.centre);
  gl.uniform1f(g.unis.scale, g.scale);
  gl.uniform1f(g.unis.psize, 5.0);
  gl.uniform4f(g.unis.tint, 0, 0, 0, 0);
  const type = g.big ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT;
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, g.buffers.tri);
  gl.drawElements(gl.TRIANGLES, 3 * g.triangles, type, 0);
  if (state.points) {
    gl.disable(gl.DEPTH_TEST);
    gl.uniform4f(g.unis.tint, 0.2, 0.9, 1.0, 1.0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, g.buffers.pts);
    gl.drawElements(gl.POINTS, state.mesh.features.length, type, 0);
  }
}

// ---- plots -----------------------------------------------------------------------------

const COLOURS = ["#ff8a65", "#4fc3f7", "#aed581", "#ffd54f", "#ba68c8", "#4db6ac", "#f06292", "#90a4ae",
  "#dce775", "#7986cb", "#ffb74d", "#81c784"];

function plot(canvas, series, now, dashedFrom) {
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  ctx.fillStyle = "#15181b";
  ctx.fillRect(0, 0, w, h);
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (const [, y] of s.points) { if (y < lo) lo = y; if (y > hi) hi = y; }
  if (!isFinite(lo)) {
    ctx.fillStyle = "#777";
    ctx.fillText("no data yet", 8, 16);
    return;
  }
  if (hi - lo < 1e-6) { hi += 1; lo -= 1; }
  const pad = 0.08 * (hi - lo);
  lo -= pad; hi += pad;
  const x = (t) => w - ((now - t) / (HISTORY_S * 1000)) * w;
  const y = (v) => h - ((v - lo) / (hi - lo)) * h;
  ctx.strokeStyle = "#333";
  ctx.beginPath();
  ctx.moveTo(0, y(0)); ctx.lineTo(w, y(0));
  ctx.stroke();
  series.forEach((s, i) => {
    ctx.strokeStyle = s.colour;
    ctx.setLineDash(i >= dashedFrom ? [4, 3] : []);
    ctx.beginPath();
    s.points.forEach(([t, v], k) => (k ? ctx.lineTo(x(t), y(v)) : ctx.moveTo(x(t), y(v))));
    ctx.stroke();
  });
  ctx.setLineDash([]);
  ctx.font = "10px sans-serif";
  series.slice(0, dashedFrom).forEach((s, i) => {
    ctx.fillStyle = s.colour;
    ctx.fillText(s.label, 6 + 70 * (i % 7), 12 + 12 * Math.floor(i / 7));
  });
  ctx.fillStyle = "#888";
  ctx.fillText(hi.toFixed(0), w - 40, 10);
  ctx.fillText(lo.toFixed(0), w - 40, h - 3);
}

function drawFaps(now) {
  const hist = state.fapHistory;
  // The FAPs that moved most over the window, at most eight.
  const ranges = [];
  for (let f = 2; f < FAP_COUNT; f++) {
    let lo = Infinity, hi = -Infinity;
    for (const s of hist) {
      const v = s.v[f];
      if (v === ABSENT) continue;
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
    if (isFinite(lo)) ranges.push([hi - lo, f]);
  }
  ranges.sort((a, b) => b[0] - a[0]);
  const series = ranges.slice(0, 8).map(([, f], i) => ({
    label: "FAP " + (f + 1),
    colour: COLOURS[i % COLOURS.length],
    points: hist.filter((s) => s.v[f] !== ABSENT).map((s) => [s.t, s.v[f]]),
  }));
  plot($("faps"), series, now, series.length);
}

function drawChannels(now) {
  const hist = state.chanHistory;
  const n = hist.reduce((m, s) => Math.max(m, s.commanded.length), 0);
  const series = [];
  for (let c = 0; c < n; c++) {
    series.push({
      label: state.chanNames[c] || "ch " + c,
      colour: COLOURS[c % COLOURS.length],
      points: hist.filter((s) => c < s.commanded.length && isFinite(s.commanded[c])).map((s) => [s.t, s.commanded[c]]),
    });
  }
  const solid = series.length;
  for (let c = 0; c < n; c++) {
    series.push({
      label: "",
      colour: COLOURS[c % COLOURS.length],
      points: hist.filter((s) => c < s.actual.length && isFinite(s.actual[c])).map((s) => [s.t, s.actual[c]]),
    });
  }
  plot($("channels"), series, now, solid);
}

// ---- the stream ------------------------------------------------------------------------

function trim(list, now) {
  while (list.length && list[0].t < now - HISTORY_S * 1000) list.shift();
}

function onFrame(buf) {
  const dv = new DataView(buf);
  if (buf.byteLength < 16 || dv.getUint32(0, true) !== MAGIC) return;
  const n = dv.getUint32(8, true);
  const faps = dv.getUint32(12, true);
  const offset = 16 + 4 * faps;
  if (!state.mesh || n !== state.mesh.vertices || buf.byteLength !== offset + 12 * n) return;
  const now = performance.now();
  state.fapHistory.push({ t: now, v: new Int32Array(buf.slice(16, offset)) });
  trim(state.fapHistory, now);
  state.positions = new Float32Array(buf, offset, 3 * n);
  state.dirty = true;
  state.framesIn++;
}

function cell(v) {
  return v === undefined || v === null ? "—" : String(v);
}

function escape(text) {
  return String(text).replace(/[<>&"]/g, (c) => ({ "<": "&lt;", ">": "&gt;", "&": "&amp;", '"': "&quot;" })[c]);
}

function us(v) {
  return v === undefined || v === null ? "—" : v.toFixed(0) + " µs";
}

// The server's PageStatus (src/view/status.rs): clock, links, heads, playing.
function onStatus(msg) {
  state.status = msg;
  $("control-state").textContent = msg.control ? "" : "(this stream takes no commands)";
  const s = msg.status;
  if (!s) {
    $("clock").textContent = "waiting for the stream";
    return;
  }
  const c = s.clock;
  const playing = s.playing ? "  [" + s.playing + "]" : "";
  $("clock").textContent = c
    ? c.elapsed_s.toFixed(1) + " s  " + c.measured_rate_hz.toFixed(1) + " Hz of " + c.rate_hz.toFixed(0) +
      "  late p50 " + us(c.late_p50_us) + " p99 " + us(c.late_p99_us) + " max " + us(c.late_max_us) +
      "  skipped " + c.skipped + playing
    : "no host clock" + playing;
  const rows = s.links.map((k) =>
    "<tr><td>" + escape(k.address) + "</td><td>" + k.sent + "</td><td>" + k.dropped + "</td><td>" +
    cell(k.corrupted) + "</td><td>" + cell(k.watchdog_trips) + "</td><td>" + k.errors + "</td><td>" + k.state + "</td></tr>");
  $("links").tBodies[0].innerHTML = rows.join("") || "<tr><td colspan=7 class=muted>no links</td></tr>";
  const now = performance.now();
  const channels = [];
  for (const h of s.heads) {
    for (const ch of h.channels) {
      channels.push({ name: (s.heads.length > 1 ? h.address + " " : "") + ch.name, commanded: ch.commanded, actual: ch.actual });
    }
  }
  state.chanNames = channels.map((ch) => ch.name);
  if (channels.length) {
    state.chanHistory.push({
      t: now,
      commanded: channels.map((ch) => (ch.commanded === null ? NaN : ch.commanded)),
      actual: channels.map((ch) => (ch.actual === null ? NaN : ch.actual)),
    });
  }
  trim(state.chanHistory, now);
}

function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    $("conn").textContent = "live";
    $("conn").className = "";
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      onStatus(JSON.parse(ev.data));
    } else {
      onFrame(ev.data);
    }
    ws.send("a");
  };
  ws.onclose = () => {
    $("conn").textContent = "disconnected (retrying)";
    $("conn").className = "down";
    setTimeout(connect, 1000);
  };
}

// ---- control ---------------------------------------------------------------------------

async function command(request) {
  const out = $("reply");
  try {
    const r = await fetch("control", { method: "POST", body: JSON.stringify(request) });
    const reply = await r.json();
    out.className = reply.ok ? "" : "err";
    out.textContent = JSON.stringify(reply);
  } catch (e) {
    out.className = "err";
    out.textContent = "no answer: " + e;
  }
}

function setupControls() {
  for (const id of ["gamma", "tau"]) {
    $(id).oninput = () => ($(id + "-v").textContent = Number($(id).value).toFixed(2));
  }
  $("play").onclick = () => command({
    cmd: "play",
    expression: $("expression").value,
    ms: Math.round(Number($("ms").value)),
    gamma: Number($("gamma").value),
    tau: Number($("tau").value),
  });
  $("neutral").onclick = () => command({ cmd: "neutral" });
  $("resume").onclick = () => command({ cmd: "resume" });
  $("estop").onclick = () => command({ cmd: "estop" });
  $("front").onclick = () => { state.view = "front"; state.dirty = true; };
  $("three").onclick = () => { state.view = "three"; state.dirty = true; };
  $("points").onchange = () => { state.points = $("points").checked; state.dirty = true; };
  const view = new URLSearchParams(location.search).get("view");
  if (view === "three") state.view = "three";
}

// The model's expressions, when the stream takes commands (the control port's `status`).
async function loadExpressions() {
  try {
    const r = await fetch("control", { method: "POST", body: JSON.stringify({ cmd: "status" }) });
    const reply = await r.json();
    if (!reply.ok || !Array.isArray(reply.expressions) || !reply.expressions.length) return;
    const select = $("expression");
    select.innerHTML = "";
    for (const name of reply.expressions) {
      const o = document.createElement("option");
      o.textContent = name;
      select.appendChild(o);
    }
  } catch (e) {
    // No answer: the built-in list stays.
  }
}

// Where a region of the face is on the page, in CSS pixels ("mouth": the lips' feature
// points, groups 8 and 2.2-2.9), as drawn in the current view; for tests and tools.
function regionBox(name) {
  const m = state.mesh;
  const g = state.gl;
  if (!m || !g) return null;
  const want = (f) => name === "mouth" ? /^8\./.test(f) || /^2\.[2-9]$/.test(f) : true;
  const rot = rotation(state.view);
  const p = state.positions || m.neutral;
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (const [f, v] of m.features) {
    if (!want(f)) continue;
    const q = [0, 1, 2].map((k) => (p[3 * v + k] - g.centre[k]) * g.scale);
    const x = rot[0] * q[0] + rot[3] * q[1] + rot[6] * q[2];
    const y = rot[1] * q[0] + rot[4] * q[1] + rot[7] * q[2];
    x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  if (!isFinite(x0)) return null;
  const r = g.gl.canvas.getBoundingClientRect();
  const px = (x) => r.left + ((x + 1) / 2) * r.width;
  const py = (y) => r.top + ((1 - y) / 2) * r.height;
  const pad = 0.25 * Math.max(px(x1) - px(x0), py(y0) - py(y1));
  return { x: px(x0) - pad, y: py(y1) - pad, width: px(x1) - px(x0) + 2 * pad, height: py(y0) - py(y1) + 2 * pad };
}

function showError(text) {
  $("error").textContent = text;
}

window.addEventListener("error", (e) => showError("error: " + e.message));
window.addEventListener("unhandledrejection", (e) => showError("error: " + e.reason));

// ---- start -----------------------------------------------------------------------------

async function main() {
  setupControls();
  const r = await fetch("mesh.json");
  state.mesh = await r.json();
  $("source").textContent = state.mesh.source + ", " + state.mesh.vertices + " vertices, " +
    state.mesh.features.length + " feature points";
  const g = setupGl($("face"), state.mesh);
  state.gl = g;
  window.fapstreamView = { regionBox, state };
  loadExpressions();
  if (!g) {
    $("source").textContent += " (this browser has no WebGL: the face cannot be drawn)";
  }
  state.dirty = true;
  connect();
  const loop = () => {
    const now = performance.now();
    if (g && state.dirty) {
      state.dirty = false;
      drawFace(g);
      state.draws++;
    }
    drawFaps(now);
    drawChannels(now);
    if (now - state.lastRateAt >= 1000) {
      const dt = (now - state.lastRateAt) / 1000;
      $("fps").textContent = (state.framesIn / dt).toFixed(0) + " frames/s in, " + (state.draws / dt).toFixed(0) + " draws/s";
      state.framesIn = 0;
      state.draws = 0;
      state.lastRateAt = now;
    }
    requestAnimationFrame(loop);
  };
  requestAnimationFrame(loop);
}

main();

// vesselsim's live viewer: reads the WebSocket stream of `vesseld serve
// --http` (layout in server/daemon/src/http/frame.rs) and draws the wall
// with a canvas, painter's algorithm and flat shading: no library, no CDN.
"use strict";

const STATES = ["disabled", "enabled", "paused", "fault"];
const ESTIMATE_STATES = ["none", "pending", "ready", "failed"];
const HISTORY = 300; // plot samples kept (10 s at 30 frames/s)

const view = {
  scene: null, rest: null, tris: null, frame: null, positions: null,
  state: "disconnected", reason: null, frames: 0,
  yaw: -0.6, pitch: 0.35, zoom: 1.0, dirty: true, colourMax: 0,
  force: [], stepP50: [], stepP99: [], overruns: [], lastOverruns: null, lastStatsT: null,
  // Each instrument's latest centreline, joints and efforts, and the drive
  // forces' history, one series per instrument.
  instruments: null, instrumentsTick: null, drive: [],
};
// For tests and for the console: what the page has received.
window.vesselsim = view;
// Opened as the master (/?role=master&token=…), the page may poke the wall.
view.master = new URLSearchParams(location.search).get("role") === "master";
view.errors = [];

const canvas = document.getElementById("scene");
const ctx = canvas.getContext("2d");

function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${proto}://${location.host}/ws${location.search}`);
  ws.binaryType = "arraybuffer";
  view.ws = ws;
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") onJson(JSON.parse(ev.data));
    else onFrame(ev.data);
  };
  ws.onclose = () => {
    setState("disconnected", "the server closed the stream; reconnecting…");
    setTimeout(connect, 1000);
  };
}

function onJson(m) {
  if (m.type === "scene") {
    view.scene = m;
    view.rest = Float64Array.from(m.rest_m);
    view.tris = Uint32Array.from(m.triangles);
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < view.rest.length; i++) {
      lo[i % 3] = Math.min(lo[i % 3], view.rest[i]);
      hi[i % 3] = Math.max(hi[i % 3], view.rest[i]);
    }
    view.centre = lo.map((l, k) => (l + hi[k]) / 2);
    view.size = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) || 1;
    showInstrumentPanel(m.instruments || []);
    view.dirty = true;
  } else if (m.type === "instruments") {
    view.instruments = m.instruments;
    view.instrumentsTick = m.tick;
    m.instruments.forEach((r, k) => {
      if (!view.drive[k]) view.drive[k] = [];
      push(view.drive[k], Math.abs(r.force_n));
    });
    view.dirty = true;
  } else if (m.type === "state") {
    setState(m.state, m.reason);
  } else if (m.type === "error") {
    // A command the server refused, and why.
    view.errors.push(m);
    document.getElementById("errors").textContent = `refused: ${m.message}`;
  }
}

function setState(state, reason) {
  view.state = state;
  view.reason = reason || null;
  const el = document.getElementById("state");
  el.className = state;
  el.textContent = state.toUpperCase();
  document.getElementById("fault").textContent =
    state === "fault" ? `FAULT: ${reason || "no reason given"}` : (state === "disconnected" ? reason : "");
  view.dirty = true;
}

function onFrame(buf) {
  const d = new DataView(buf);
  const magic = String.fromCharCode(d.getUint8(0), d.getUint8(1), d.getUint8(2), d.getUint8(3));
  if (magic !== "VSF1" || !view.scene) return;
  const n = d.getUint32(4, true);
  const f64 = (i) => d.getFloat64(32 + 8 * i, true);
  const flags = d.getUint32(28, true);
  const frame = {
    tick: Number(d.getBigUint64(8, true)),
    simTime: d.getFloat64(16, true),
    state: STATES[d.getUint32(24, true)] || "fault",
    hasTool: (flags & 1) !== 0,
    hasStats: (flags & 2) !== 0,
    force: [f64(0), f64(1), f64(2)],
    toolPos: [f64(3), f64(4), f64(5)],
    toolQuat: [f64(6), f64(7), f64(8), f64(9)],
    stepP50: f64(10), stepP99: f64(11), overruns: f64(12),
    // The model's error by its latest check against its fine model.
    errorState: ESTIMATE_STATES[(flags >> 2) & 3],
    errorForce: f64(14), errorForceRel: f64(15), errorDisp: f64(16),
  };
  if (n !== view.scene.vertices) return;
  view.positions = new Float32Array(buf.slice(view.scene.frame_header_bytes));
  view.frame = frame;
  view.frames += 1;
  const fmag = Math.hypot(...frame.force);
  push(view.force, fmag);
  if (frame.hasStats) {
    push(view.stepP50, frame.stepP50);
    push(view.stepP99, frame.stepP99);
    // Overruns are counted since start and updated once a second: the rise
    // from one frame to the next is the last second's skipped ticks.
    const last = view.lastOverruns;
    push(view.overruns, last === null ? 0 : Math.max(0, frame.overruns - last));
    view.lastOverruns = frame.overruns;
  }
  view.dirty = true;
}

function push(a, v) {
  a.push(v);
  if (a.length > HISTORY) a.shift();
}

// --- the camera -------------------------------------------------------------

function camera() {
  const w = canvas.width, h = canvas.height;
  const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw);
  const cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const dist = 1.5 * view.size / view.zoom;
  const focal = 0.9 * Math.min(w, h) / (2 * Math.tan(0.35));
  const c = view.centre;
  // World → view: yaw about z, then pitch about x; the camera looks along −z.
  return {
    dist, focal, w, h,
    toView(p) {
      const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
      const x1 = cy * x - sy * y, y1 = sy * x + cy * y;
      const y2 = cp * y1 - sp * z, z2 = sp * y1 + cp * z;
      return [x1, z2, y2 + dist]; // screen x, screen y (up), depth
    },
    project(v) {
      return [w / 2 + focal * v[0] / v[2], h / 2 - focal * v[1] / v[2]];
    },
  };
}

// A perceptual ramp (dark blue → teal → yellow), t in [0, 1].
function colour(t, shade) {
  const stops = [[48, 18, 59], [40, 110, 190], [30, 180, 160], [150, 215, 70], [250, 230, 40]];
  const x = Math.min(Math.max(t, 0), 1) * (stops.length - 1);
  const i = Math.min(Math.floor(x), stops.length - 2), f = x - i;
  const c = stops[i].map((a, k) => a + f * (stops[i + 1][k] - a));
  return `rgb(${(c[0] * shade) | 0},${(c[1] * shade) | 0},${(c[2] * shade) | 0})`;
}

function lengthLabel(m) {
  const mm = m * 1e3;
  if (mm === 0) return "0";
  if (mm < 0.1) return `${(mm * 1e3).toPrecision(2)} µm`;
  return `${mm.toPrecision(2)} mm`;
}

function draw() {
  requestAnimationFrame(draw);
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w; canvas.height = h; view.dirty = true;
  }
  if (!view.dirty) return;
  view.dirty = false;
  ctx.fillStyle = "#101418";
  ctx.fillRect(0, 0, w, h);
  if (!view.scene || !view.positions) {
    ctx.fillStyle = "#7d8b99";
    ctx.fillText("waiting for the first frame…", 20, 40);
    return;
  }
  const cam = camera();
  const P = view.positions, R = view.rest, T = view.tris, n = P.length / 3;
  const vv = new Array(n), sp = new Array(n), disp = new Float32Array(n);
  let maxDisp = 0;
  for (let i = 0; i < n; i++) {
    const p = [P[3 * i], P[3 * i + 1], P[3 * i + 2]];
    disp[i] = Math.hypot(p[0] - R[3 * i], p[1] - R[3 * i + 1], p[2] - R[3 * i + 2]);
    maxDisp = Math.max(maxDisp, disp[i]);
    vv[i] = cam.toView(p);
    sp[i] = cam.project(vv[i]);
  }
  // The colour range follows the largest displacement, falling slowly so that
  // a released dent does not flash the scale.
  view.colourMax = Math.max(maxDisp, 0.97 * view.colourMax, 1e-9);
  const order = [];
  for (let t = 0; t < T.length / 3; t++) {
    const a = T[3 * t], b = T[3 * t + 1], c = T[3 * t + 2];
    order.push([vv[a][2] + vv[b][2] + vv[c][2], t]);
  }
  order.sort((x, y) => y[0] - x[0]); // far first
  view.drawn = { order, sp };
  for (const [, t] of order) {
    const a = T[3 * t], b = T[3 * t + 1], c = T[3 * t + 2];
    const A = vv[a], B = vv[b], C = vv[c];
    const u = [B[0] - A[0], B[1] - A[1], B[2] - A[2]], v = [C[0] - A[0], C[1] - A[1], C[2] - A[2]];
    const nx = u[1] * v[2] - u[2] * v[1], ny = u[2] * v[0] - u[0] * v[2], nz = u[0] * v[1] - u[1] * v[0];
    const nl = Math.hypot(nx, ny, nz) || 1;
    const lambert = Math.abs((0.3 * nx + 0.5 * ny - 0.8 * nz) / nl) / Math.hypot(0.3, 0.5, 0.8);
    const fill = colour((disp[a] + disp[b] + disp[c]) / 3 / view.colourMax, 0.35 + 0.65 * lambert);
    ctx.beginPath();
    ctx.moveTo(sp[a][0], sp[a][1]); ctx.lineTo(sp[b][0], sp[b][1]); ctx.lineTo(sp[c][0], sp[c][1]);
    ctx.closePath();
    ctx.fillStyle = fill; ctx.strokeStyle = fill;
    ctx.fill(); ctx.stroke();
  }
  drawTool(cam);
  drawInstruments(cam);
  drawColourBar(w, h);
  drawScaleBar(cam, w, h);
  drawReadout();
  drawPlots();
}

function drawTool(cam) {
  const f = view.frame, tool = view.scene.tool;
  if (!f || !f.hasTool || !tool) return;
  const c = cam.toView(f.toolPos);
  if (c[2] <= 0) return;
  const s = cam.project(c);
  const r = cam.focal * tool.radius_m / c[2];
  ctx.strokeStyle = "#f0f0f0"; ctx.lineWidth = 2;
  if (tool.shape === "capsule" && tool.length_m > 0) {
    // The core runs behind the tip along the tool's −z, rotated by its quaternion.
    const [w, x, y, z] = f.toolQuat;
    const ax = [-(2 * (x * z + w * y)), -(2 * (y * z - w * x)), -(1 - 2 * (x * x + y * y))];
    const back = f.toolPos.map((p, k) => p + tool.length_m * ax[k]);
    const e = cam.project(cam.toView(back));
    ctx.lineWidth = Math.max(2, 2 * r);
    ctx.strokeStyle = "rgba(240,240,240,0.55)";
    ctx.beginPath(); ctx.moveTo(s[0], s[1]); ctx.lineTo(e[0], e[1]); ctx.stroke();
    ctx.lineWidth = 2; ctx.strokeStyle = "#f0f0f0";
  }
  ctx.beginPath(); ctx.arc(s[0], s[1], Math.max(r, 2), 0, 2 * Math.PI); ctx.stroke();
  const fm = Math.hypot(...f.force);
  if (fm > 0) {
    // The force on the tool: its direction, its length growing with |F| up to a fifth of the scene.
    // Saturating, so that a light touch shows and a hard press stays on screen.
    const k = 0.2 * view.size / (fm + 0.05);
    const tip = f.toolPos.map((p, i) => p + k * f.force[i]);
    const e = cam.project(cam.toView(tip));
    ctx.strokeStyle = "#ff5a36"; ctx.fillStyle = "#ff5a36"; ctx.lineWidth = 3;
    ctx.beginPath(); ctx.moveTo(s[0], s[1]); ctx.lineTo(e[0], e[1]); ctx.stroke();
    const ang = Math.atan2(e[1] - s[1], e[0] - s[0]);
    ctx.beginPath();
    ctx.moveTo(e[0], e[1]);
    ctx.lineTo(e[0] - 10 * Math.cos(ang - 0.4), e[1] - 10 * Math.sin(ang - 0.4));
    ctx.lineTo(e[0] - 10 * Math.cos(ang + 0.4), e[1] - 10 * Math.sin(ang + 0.4));
    ctx.fill();
    ctx.fillText(`F = ${fm.toPrecision(3)} N`, e[0] + 6, e[1] - 6);
  }
  ctx.lineWidth = 1;
}

// A guidewire light, a catheter amber; a perforating tip red.
const INSTRUMENT_COLOUR = { guidewire: "#f4f4f4", catheter: "#ffb347" };

// Each instrument's inserted centreline, drawn over the wall with its
// radius, its tip, and the wall's force on the tip.
function drawInstruments(cam) {
  const list = view.instruments, desc = (view.scene && view.scene.instruments) || [];
  view.drawnInstruments = [];
  if (!list) return;
  list.forEach((r, k) => {
    const P = r.points_m, n = P.length / 3;
    const screen = [];
    let radiusPx = 0;
    for (let i = 0; i < n; i++) {
      const v = cam.toView([P[3 * i], P[3 * i + 1], P[3 * i + 2]]);
      if (v[2] <= 0) continue;
      screen.push(cam.project(v));
      radiusPx = Math.max(radiusPx, cam.focal * r.radius_m / v[2]);
    }
    view.drawnInstruments.push(screen);
    if (screen.length < 2) return;
    const kind = desc[k] ? desc[k].kind : "guidewire";
    const colour = INSTRUMENT_COLOUR[kind] || INSTRUMENT_COLOUR.guidewire;
    ctx.strokeStyle = colour; ctx.lineWidth = Math.max(3, 2 * radiusPx);
    ctx.lineJoin = "round"; ctx.lineCap = "round";
    ctx.beginPath();
    ctx.moveTo(screen[0][0], screen[0][1]);
    for (const p of screen.slice(1)) ctx.lineTo(p[0], p[1]);
    ctx.stroke();
    const tip = screen[screen.length - 1];
    ctx.fillStyle = r.perforation ? "#ff2020" : colour;
    ctx.beginPath(); ctx.arc(tip[0], tip[1], Math.max(4, 1.5 * radiusPx), 0, 2 * Math.PI); ctx.fill();
    const fm = Math.hypot(...r.tip_force_n);
    if (fm > 0) {
      const k2 = 0.1 * view.size / (fm + 0.05);
      const e = cam.project(cam.toView(r.tip_m.map((p, i) => p + k2 * r.tip_force_n[i])));
      ctx.strokeStyle = "#ff5a36"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(tip[0], tip[1]); ctx.lineTo(e[0], e[1]); ctx.stroke();
    }
  });
  ctx.lineWidth = 1; ctx.lineCap = "butt";
}

function drawColourBar(w, h) {
  const x = w - 40, y0 = 40, y1 = h - 80;
  for (let y = y0; y <= y1; y++) {
    ctx.fillStyle = colour((y1 - y) / (y1 - y0), 1);
    ctx.fillRect(x, y, 16, 1);
  }
  ctx.fillStyle = "#dde3ea"; ctx.textAlign = "right";
  ctx.fillText(lengthLabel(view.colourMax), x - 4, y0 + 8);
  ctx.fillText(lengthLabel(view.colourMax / 2), x - 4, (y0 + y1) / 2 + 4);
  ctx.fillText("0", x - 4, y1 + 4);
  ctx.fillText("|u|", x + 14, y0 - 10);
  ctx.textAlign = "left";
}

function drawScaleBar(cam, w, h) {
  // A round length near a fifth of the scene, at the scene's centre depth.
  const target = view.size / 5;
  const p10 = Math.pow(10, Math.floor(Math.log10(target)));
  const len = [1, 2, 5, 10].map((m) => m * p10).filter((l) => l <= target).pop() || p10;
  const px = cam.focal * len / cam.dist;
  const x = 20, y = h - 30;
  ctx.strokeStyle = "#dde3ea"; ctx.fillStyle = "#dde3ea"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + px, y);
  ctx.moveTo(x, y - 5); ctx.lineTo(x, y + 5); ctx.moveTo(x + px, y - 5); ctx.lineTo(x + px, y + 5);
  ctx.stroke(); ctx.lineWidth = 1;
  ctx.fillText(lengthLabel(len), x, y - 10);
}

// What the error estimate says, beside the force it qualifies.
function errorReadout(f) {
  if (!f.hasStats) return "model error: after the first second";
  switch (f.errorState) {
    case "none": return "model error: none estimated (a full model: nothing finer checks it)";
    case "pending": return "model error: pending (its fine model is being built)";
    case "failed": return "model error: the last check failed (see the server log)";
  }
  const disp = `shape ±${lengthLabel(f.errorDisp)}`;
  if (!Number.isFinite(f.errorForce)) return `model error: ${disp}`;
  return `model error: |F| ${f.errorForce >= 0 ? "+" : "−"}${Math.abs(f.errorForce).toPrecision(2)} N ` +
    `(${(100 * f.errorForceRel).toFixed(1)} %) · ${disp}`;
}

function drawReadout() {
  const f = view.frame;
  const fm = Math.hypot(...f.force);
  document.getElementById("readout").innerHTML =
    `sim time ${f.simTime.toFixed(3)} s · tick ${f.tick}<br>` +
    `max |u| ${lengthLabel(view.colourMax)} · |F| ${fm.toPrecision(3)} N<br>` +
    `<span id="model-error">${errorReadout(f)}</span><br>` +
    (f.hasStats ? `step p50 ${f.stepP50.toFixed(0)} µs · p99 ${f.stepP99.toFixed(0)} µs · skipped ${f.overruns}` : "step statistics after the first second") +
    instrumentReadout();
  if (view.state !== f.state && view.state !== "fault") setState(f.state, view.reason);
  ctx.fillStyle = "#dde3ea";
  ctx.fillText(`t = ${f.simTime.toFixed(3)} s`, 20, 44);
}

// One line per instrument: joints (measured_js), the drive's force and
// torque (measured_jf), contacts, and a perforation warning.
function instrumentReadout() {
  if (!view.instruments) return "";
  const desc = view.scene.instruments || [];
  return view.instruments.map((r, k) => {
    const name = desc[k] ? desc[k].name : `instrument ${k}`;
    const warn = r.perforation ? ` · <b style="color:#ff6b6b">tip force above perforation</b>` : "";
    return `<br>${name}: ${(r.insertion_m * 1e3).toFixed(1)} mm · ${(r.rotation_rad * 180 / Math.PI).toFixed(0)}° · ` +
      `F ${r.force_n.toFixed(3)} N · τ ${(r.torque_nm * 1e3).toFixed(3)} mN·m · ${r.contacts} contacts${warn}`;
  }).join("");
}

const DRIVE_COLOURS = ["#f4f4f4", "#ffb347", "#5ab0ff", "#c08bff"];

function drawPlots() {
  plot("plot-force", [[view.force, "#ff5a36"]]);
  if (view.drive.length) plot("plot-drive", view.drive.map((s, k) => [s, DRIVE_COLOURS[k % 4]]));
  plot("plot-step", [[view.stepP50, "#5ab0ff"], [view.stepP99, "#c08bff"]]);
  plot("plot-overruns", [[view.overruns, "#ffd24a"]]);
}

function plot(id, series) {
  const c = document.getElementById(id), g = c.getContext("2d");
  g.fillStyle = "#0f1317"; g.fillRect(0, 0, c.width, c.height);
  let max = 0;
  for (const [s] of series) for (const v of s) max = Math.max(max, v);
  max = max > 0 ? max * 1.1 : 1;
  for (const [s, col] of series) {
    g.strokeStyle = col; g.beginPath();
    s.forEach((v, i) => {
      const x = (i / Math.max(HISTORY - 1, 1)) * c.width, y = c.height - (v / max) * (c.height - 12);
      if (i === 0) g.moveTo(x, y); else g.lineTo(x, y);
    });
    g.stroke();
  }
  g.fillStyle = "#9fb0c2"; g.fillText(max.toPrecision(3), 4, 10);
}

// --- poking the wall (master pages) -------------------------------------------

// The drawn wall's point under the screen point (x, y): the nearest drawn
// triangle that contains it, and the point at its barycentric coordinates.
function pick(x, y) {
  if (!view.drawn) return null;
  const { order, sp } = view.drawn, T = view.tris, P = view.positions;
  for (let k = order.length - 1; k >= 0; k--) {
    const t = order[k][1], a = T[3 * t], b = T[3 * t + 1], c = T[3 * t + 2];
    const [ax, ay] = sp[a], [bx, by] = sp[b], [cx, cy] = sp[c];
    const det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy);
    if (Math.abs(det) < 1e-12) continue;
    const l1 = ((by - cy) * (x - cx) + (cx - bx) * (y - cy)) / det;
    const l2 = ((cy - ay) * (x - cx) + (ax - cx) * (y - cy)) / det;
    const l3 = 1 - l1 - l2;
    if (l1 < 0 || l2 < 0 || l3 < 0) continue;
    return [0, 1, 2].map((i) => l1 * P[3 * a + i] + l2 * P[3 * b + i] + l3 * P[3 * c + i]);
  }
  return null;
}

function send(cmd) {
  if (view.ws && view.ws.readyState === WebSocket.OPEN) view.ws.send(JSON.stringify(cmd));
}

// Shift-press pushes the wall away from the viewer with the force in the
// panel; releasing the button clears it.
function poke(e) {
  const r = canvas.getBoundingClientRect();
  const at = pick(e.clientX - r.left, e.clientY - r.top);
  if (!at) return false;
  const f = Number(document.getElementById("poke-force").value) || 0;
  const cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw);
  const into = [cp * sy, cp * cy, -sp]; // the camera's forward axis in the world
  send({ type: "servo_cf", force_n: into.map((c) => f * c), surface_point: at });
  view.poking = true;
  return true;
}

if (view.master) {
  document.getElementById("master").style.display = "block";
  // The master's heartbeat: a page that freezes or is closed stops it,
  // and the server releases the tool after master_silence_s.
  setInterval(() => send({ type: "ping" }), 250);
}

// --- pushing and turning the instruments (master pages) ------------------------

// The panel appears for a master of a scene with instruments; each held
// button (or arrow key) is a servo_jv at the panel's rates, capped at the
// scene's, and letting go is a servo_jv of zero. The server checks every
// one as it checks every transport's.
function showInstrumentPanel(instruments) {
  document.getElementById("drive").style.display = instruments.length ? "block" : "none";
  if (!view.master || !instruments.length) return;
  const sel = document.getElementById("instrument");
  sel.innerHTML = "";
  instruments.forEach((d, k) => {
    const o = document.createElement("option");
    o.value = k; o.textContent = `${d.name} (${d.kind})`;
    sel.appendChild(o);
  });
  document.getElementById("instrument-master").style.display = "block";
}

function jointRates(dir) {
  const k = Number(document.getElementById("instrument").value) || 0;
  const d = view.scene.instruments[k];
  const speed = Math.min(Number(document.getElementById("jv-speed").value) / 1e3 || 0, d.max_speed_m_s);
  const turn = Math.min(Number(document.getElementById("jv-turn").value) * Math.PI / 180 || 0, d.max_turn_rate_rad_s);
  return { type: "servo_jv", instrument: k, insertion: dir[0] * speed, rotation: dir[1] * turn };
}

function drive(dir) {
  if (!view.scene || !(view.scene.instruments || []).length) return;
  send(jointRates(dir));
  view.driving = dir[0] !== 0 || dir[1] !== 0;
}

for (const b of document.querySelectorAll("[data-jv]")) {
  const dir = b.dataset.jv.split(",").map(Number);
  b.addEventListener("mousedown", () => drive(dir));
  b.addEventListener("mouseup", () => drive([0, 0]));
  b.addEventListener("mouseleave", () => { if (view.driving) drive([0, 0]); });
}

const ARROWS = { ArrowUp: [1, 0], ArrowDown: [-1, 0], ArrowLeft: [0, 1], ArrowRight: [0, -1] };
window.addEventListener("keydown", (e) => {
  if (!view.master || !ARROWS[e.key] || e.repeat || e.target.tagName === "INPUT") return;
  e.preventDefault();
  drive(ARROWS[e.key]);
});
window.addEventListener("keyup", (e) => {
  if (view.master && ARROWS[e.key] && view.driving) drive([0, 0]);
});

// --- orbit and zoom -----------------------------------------------------------

let drag = null;
canvas.addEventListener("mousedown", (e) => {
  if (view.master && e.shiftKey && poke(e)) return;
  drag = [e.clientX, e.clientY];
});
window.addEventListener("mouseup", () => {
  drag = null;
  if (view.poking) {
    send({ type: "clear_forces" });
    view.poking = false;
  }
});
window.addEventListener("mousemove", (e) => {
  if (!drag) return;
  view.yaw += 0.01 * (e.clientX - drag[0]);
  view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + 0.01 * (e.clientY - drag[1])));
  drag = [e.clientX, e.clientY];
  view.dirty = true;
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  view.zoom = Math.max(0.2, Math.min(20, view.zoom * Math.exp(-0.001 * e.deltaY)));
  view.dirty = true;
}, { passive: false });
canvas.addEventListener("dblclick", () => { view.yaw = -0.6; view.pitch = 0.35; view.zoom = 1; view.dirty = true; });

connect();
requestAnimationFrame(draw);

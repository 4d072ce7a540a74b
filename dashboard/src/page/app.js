// The live page: loads the last seconds the server kept (/api/history), then polls
// /api/state, keeps the last WINDOW_S of cycles, draws and prints them.
// Read-only: it only ever sends GET requests.
"use strict";

const WINDOW_S = 10;
const LEG_COLOURS = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"];
const AXIS_COLOURS = ["#d62728", "#2ca02c", "#1f77b4"];
const history = []; // {t, err[6], pos[3], ang[3]}
let updates = 0;
let lastCycle = -1;
let period = 50;
let failures = 0;

const $ = (id) => document.getElementById(id);
const fixed = (v, digits) => (v === null || v === undefined || !Number.isFinite(v)) ? "–" : v.toFixed(digits);
const set = (id, text) => { const e = $(id); if (e.textContent !== text) e.textContent = text; };

function strokeColour(f) {
  // Green (none of the stroke) through yellow to red (all of it).
  const c = Math.min(1, Math.max(0, Number.isFinite(f) ? f : 0));
  return `hsl(${120 * (1 - c)}, 75%, 42%)`;
}

function showStatus(info, lost) {
  const badge = $("status");
  let cls, text;
  if (lost) { cls = "lost"; text = info && info.stop ? `ended: ${info.stop}` : "connection lost"; }
  else if (!info || info.stop === null) { cls = "running"; text = "running"; }
  else if (info.stop === "completed") { cls = "completed"; text = "completed"; }
  else { cls = "stopped"; text = "stopped"; }
  badge.className = `badge ${cls}`;
  badge.textContent = text;
}

let lastInfo = null;
// The last plate joints estimated: drawn (greyed) through a cycle whose estimate was refused.
let lastPlate = null;

function show(state) {
  const info = state.info;
  lastInfo = info;
  period = state.poll_period_ms || period;
  set("command", info.command);
  set("source", info.source);
  set("scheduling", info.scheduling || "–");
  set("stop", info.stop === null ? "running" : info.stop);
  set("config-rate", fixed(info.rate_hz, 0));
  set("published", String(state.published));
  set("skipped", String(state.skipped));
  showStatus(info, false);
  const s = state.snapshot;
  if (!s) return;
  updates += 1;
  set("updates", String(updates));
  set("cycle", String(s.cycle));
  set("time", fixed(s.time_s, 3));
  const c = s.counters;
  set("rate", fixed(c.rate_hz, 1));
  set("p99", fixed(c.cycle_p99_ms, 3));
  set("missed", String(c.missed_deadlines));
  set("retries", String(c.retries));
  set("failed", String(c.failed_cycles));
  for (let i = 0; i < 6; i++) {
    set(`sp-${i + 1}`, fixed(s.setpoint_mm[i], 3));
    set(`meas-${i + 1}`, fixed(s.measured_mm[i], 3));
    set(`err-${i + 1}`, fixed(s.error_mm[i], 3));
    set(`stroke-${i + 1}`, Number.isFinite(s.stroke_fraction[i]) ? `${(100 * s.stroke_fraction[i]).toFixed(1)} %` : "–");
    $(`stroke-${i + 1}`).style.color = strokeColour(s.stroke_fraction[i]);
  }
  const p = s.pose;
  set("pose-x", p ? fixed(p.x_mm, 3) : "–");
  set("pose-y", p ? fixed(p.y_mm, 3) : "–");
  set("pose-z", p ? fixed(p.z_mm, 3) : "–");
  set("pose-roll", p ? fixed(p.roll_deg, 3) : "–");
  set("pose-pitch", p ? fixed(p.pitch_deg, 3) : "–");
  set("pose-yaw", p ? fixed(p.yaw_deg, 3) : "–");
  if (s.stream) {
    $("stream-block").hidden = false;
    set("stream-received", String(s.stream.received));
    set("stream-accepted", String(s.stream.accepted));
    set("stream-clamped", String(s.stream.clamped));
    const rejected = s.stream.rejected.map((r) => `${r.reason} ${r.count}`).join(", ");
    set("stream-rejected", rejected || "none");
  }
  remember(s.cycle, s.time_s, s.error_mm, p);
  if (s.plate_joints) lastPlate = s.plate_joints;
  drawPlatform("top", s, 0, 1);
  drawPlatform("side", s, 0, 2);
  plot("plot-errors", (h) => h.err, LEG_COLOURS, ["1", "2", "3", "4", "5", "6"]);
  // z on a plot of its own: hundreds of mm above the base, it would flatten x and y.
  plot("plot-position", (h) => h.pos.slice(0, 2), AXIS_COLOURS.slice(0, 2), ["x", "y"]);
  plot("plot-height", (h) => h.pos.slice(2), AXIS_COLOURS.slice(2), ["z"]);
  plot("plot-angles", (h) => h.ang, AXIS_COLOURS, ["roll", "pitch", "yaw"]);
}

// Adds a cycle to the plotted window unless it is not newer than the last one (a repeated
// poll, or a history sample the page has already).
function remember(cycle, t, err, p) {
  if (cycle <= lastCycle) return;
  lastCycle = cycle;
  // JSON has no NaN: a leg not read yet comes as null.
  history.push({
    t,
    err: err.map((v) => (v === null ? NaN : v)),
    pos: p ? [p.x_mm, p.y_mm, p.z_mm] : [NaN, NaN, NaN],
    ang: p ? [p.roll_deg, p.pitch_deg, p.yaw_deg] : [NaN, NaN, NaN],
  });
  while (history.length && history[0].t < t - WINDOW_S) history.shift();
  set("plotted", String(history.length));
  set("plotted-span", (history[history.length - 1].t - history[0].t).toFixed(1));
}

// One projection of the platform: axes a (right) and b (up) of the base frame.
function drawPlatform(id, s, a, b) {
  const canvas = $(id);
  const g = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  g.clearRect(0, 0, w, h);
  const plate = s.plate_joints || lastPlate;
  const stale = !s.plate_joints;
  const points = s.base_joints.concat(plate || []);
  let across = 1, up = 1;
  for (const q of points) { across = Math.max(across, Math.abs(q[a])); up = Math.max(up, Math.abs(q[b])); }
  // True proportions: one scale for both axes. The top view is centred; the side view stands
  // the base near the bottom edge.
  const side = b === 2;
  const scale = side
    ? Math.min((0.44 * w) / across, (0.8 * h) / up)
    : (0.44 * Math.min(w, h)) / Math.max(across, up);
  const cy = side ? h * 0.9 : h / 2;
  const proj = (q) => [w / 2 + scale * q[a], cy - scale * q[b]];
  g.lineWidth = 1;
  g.strokeStyle = "#aab";
  polygon(g, s.base_joints.map(proj));
  g.globalAlpha = stale ? 0.35 : 1;
  if (plate) {
    g.strokeStyle = "#335";
    g.fillStyle = "rgba(60, 90, 160, 0.12)";
    polygon(g, plate.map(proj), true);
    g.lineWidth = 4;
    for (let i = 0; i < 6; i++) {
      const [x0, y0] = proj(s.base_joints[i]);
      const [x1, y1] = proj(plate[i]);
      g.strokeStyle = strokeColour(s.stroke_fraction[i]);
      g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
    }
  }
  g.fillStyle = "#556";
  for (const q of s.base_joints) dot(g, proj(q), 4);
  g.font = "11px sans-serif";
  if (plate) {
    g.fillStyle = "#24c";
    for (const q of plate) dot(g, proj(q), 4);
    g.fillStyle = "#222";
    plate.forEach((q, i) => { const [x, y] = proj(q); g.fillText(String(i + 1), x + 6, y - 6); });
  }
  g.globalAlpha = 1;
  if (stale) {
    g.fillStyle = "#b03a2e";
    g.fillText(plate ? "no pose estimate this cycle: the last one shown" : "no pose estimate yet", 10, 16);
  }
}

function polygon(g, pts, fill) {
  g.beginPath();
  pts.forEach(([x, y], i) => (i ? g.lineTo(x, y) : g.moveTo(x, y)));
  g.closePath();
  if (fill) g.fill();
  g.stroke();
}

function dot(g, [x, y], r) {
  g.beginPath(); g.arc(x, y, r, 0, 2 * Math.PI); g.fill();
}

// Traces of `pick(h)[k]` over the window, with a zero line and the range printed.
function plot(id, pick, colours, names) {
  const canvas = $(id);
  const g = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  const left = 52, right = 60, top = 8, bottom = 18;
  g.clearRect(0, 0, w, h);
  if (!history.length) return;
  const tEnd = history[history.length - 1].t;
  const tStart = tEnd - WINDOW_S;
  let lo = Infinity, hi = -Infinity;
  for (const e of history) for (const v of pick(e)) if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
  if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
  const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
  const X = (t) => left + ((t - tStart) / WINDOW_S) * (w - left - right);
  const Y = (v) => top + ((hi - v) / (hi - lo)) * (h - top - bottom);
  g.strokeStyle = "#d5d8de"; g.lineWidth = 1;
  g.strokeRect(left, top, w - left - right, h - top - bottom);
  if (lo < 0 && hi > 0) { g.beginPath(); g.moveTo(left, Y(0)); g.lineTo(w - right, Y(0)); g.stroke(); }
  g.fillStyle = "#556"; g.font = "11px sans-serif";
  g.fillText(hi.toPrecision(3), 4, top + 10);
  g.fillText(lo.toPrecision(3), 4, h - bottom);
  g.fillText(`${tStart.toFixed(1)} s`, left, h - 4);
  g.fillText(`${tEnd.toFixed(1)} s`, w - right - 36, h - 4);
  colours.forEach((colour, k) => {
    g.strokeStyle = colour; g.lineWidth = 1.5; g.beginPath();
    let pen = false;
    for (const e of history) {
      const v = pick(e)[k];
      if (!Number.isFinite(v)) { pen = false; continue; }
      const x = X(e.t), y = Y(v);
      if (pen) g.lineTo(x, y); else { g.moveTo(x, y); pen = true; }
    }
    g.stroke();
    g.fillStyle = colour;
    g.fillText(names[k], w - right + 8 + 26 * Math.floor(k / 3), top + 12 + 14 * (k % 3));
  });
}

async function poll() {
  const started = performance.now();
  try {
    const response = await fetch("/api/state", { cache: "no-store" });
    if (!response.ok) throw new Error(`HTTP ${response.status}`);
    show(await response.json());
    failures = 0;
  } catch (e) {
    failures += 1;
    if (failures >= 3) showStatus(lastInfo, true);
  }
  setTimeout(poll, Math.max(0, period - (performance.now() - started)));
}

// The seconds before the page was opened, then the live polls; a page that cannot get them
// still polls.
async function start() {
  try {
    const response = await fetch("/api/history", { cache: "no-store" });
    if (!response.ok) throw new Error(`HTTP ${response.status}`);
    for (const h of (await response.json()).samples) remember(h.cycle, h.time_s, h.error_mm, h.pose);
  } catch (e) {
    console.warn(`no history: ${e}`);
  }
  poll();
}

start();

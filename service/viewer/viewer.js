// SFMGNet viewer: draws one session from its server-sent events (GET
// /v1/sessions/{id}/events). Nothing here computes a prediction or a force: every position,
// trajectory, force and probability drawn is one the service sent.
"use strict";

const FORCES = [["goal", "#2ca02c"], ["obstacle", "#7f7f7f"], ["pedestrian", "#ff7f0e"],
                ["group", "#9467bd"], ["total", "#d62728"]];
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                 "#bcbd22", "#7f7f7f"];
const MAX_FRAMES = 300;
const LONGEST_ARROW_M = 1.5;  // the selected person's largest force is drawn this long

const canvas = document.getElementById("scene");
const context = canvas.getContext("2d");
const slider = document.getElementById("time");
const personSelect = document.getElementById("person");
const frames = [];
let shown = -1;          // index into frames; follows the newest while live
let live = true;
let selected = "";
let view = null;         // {scale, x0, y0}: screen = ((x - x0) * scale, (y0 - y) * scale)
let userView = false;    // the user zoomed or panned: stop following the people
let abort = null;

function colourOf(id) {
  let h = 0;
  for (const c of String(id)) h = (h * 31 + c.charCodeAt(0)) >>> 0;
  return PALETTE[h % PALETTE.length];
}

function toScreen([x, y]) { return [(x - view.x0) * view.scale, (view.y0 - y) * view.scale]; }
function toWorld(px, py) { return [px / view.scale + view.x0, view.y0 - py / view.scale]; }

function fitView(frame) {
  const points = [];
  for (const a of frame.observed) points.push(a.position);
  for (const a of frame.prediction.agents) for (const p of a.trajectory || []) points.push(p);
  if (!points.length) return;
  const xs = points.map(p => p[0]), ys = points.map(p => p[1]);
  const [minX, maxX, minY, maxY] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const scale = Math.min(canvas.width / (maxX - minX + 4), canvas.height / (maxY - minY + 4));
  view = {scale, x0: (minX + maxX) / 2 - canvas.width / 2 / scale,
          y0: (minY + maxY) / 2 + canvas.height / 2 / scale};
}

function line(points, colour, width, dash = [], alpha = 1) {
  if (points.length < 2) return;
  context.save();
  context.globalAlpha = alpha;
  context.strokeStyle = colour;
  context.lineWidth = width;
  context.setLineDash(dash);
  context.beginPath();
  points.forEach((p, i) => { const [sx, sy] = toScreen(p); i ? context.lineTo(sx, sy) : context.moveTo(sx, sy); });
  context.stroke();
  context.restore();
}

function arrow(from, vector, colour, metresPerUnit) {
  const to = [from[0] + vector[0] * metresPerUnit, from[1] + vector[1] * metresPerUnit];
  line([from, to], colour, 2.5);
  const [ax, ay] = toScreen(to), [bx, by] = toScreen(from);
  const angle = Math.atan2(ay - by, ax - bx);
  context.fillStyle = colour;
  context.beginPath();
  context.moveTo(ax, ay);
  context.lineTo(ax - 9 * Math.cos(angle - 0.4), ay - 9 * Math.sin(angle - 0.4));
  context.lineTo(ax - 9 * Math.cos(angle + 0.4), ay - 9 * Math.sin(angle + 0.4));
  context.fill();
}

// The 90 % ellipse of a position's covariance [sxx, sxy, syy] (m²), as a polyline in metres:
// radii sqrt(4.605 λ) along the covariance's eigenvectors.
const ELLIPSE_RADIUS_SQ = 4.605;
const ELLIPSE_STEPS = [3, 7, 11];  // 1.6 s, 3.2 s and 4.8 s ahead
function ellipse(centre, [sxx, sxy, syy]) {
  const mean = (sxx + syy) / 2, half = Math.hypot((sxx - syy) / 2, sxy);
  const major = Math.sqrt(ELLIPSE_RADIUS_SQ * (mean + half));
  const minor = Math.sqrt(ELLIPSE_RADIUS_SQ * Math.max(mean - half, 0));
  const angle = 0.5 * Math.atan2(2 * sxy, sxx - syy);
  const points = [];
  for (let k = 0; k <= 32; k++) {
    const t = 2 * Math.PI * k / 32, u = major * Math.cos(t), v = minor * Math.sin(t);
    points.push([centre[0] + u * Math.cos(angle) - v * Math.sin(angle),
                 centre[1] + u * Math.sin(angle) + v * Math.cos(angle)]);
  }
  return points;
}

function draw() {
  canvas.width = canvas.clientWidth;
  canvas.height = canvas.clientHeight;
  context.clearRect(0, 0, canvas.width, canvas.height);
  if (shown < 0) return;
  const frame = frames[shown];
  if (!view || !userView) fitView(frame);
  const obstacles = frame.obstacles || {segments: [], circles: []};
  for (const [a, b] of obstacles.segments || []) line([a, b], "#000", 2.5);
  for (const c of obstacles.circles || []) {
    const [sx, sy] = toScreen(c.center);
    context.strokeStyle = "#000";
    context.lineWidth = 2;
    context.beginPath();
    context.arc(sx, sy, c.radius * view.scale, 0, 2 * Math.PI);
    context.stroke();
  }
  const now = new Map(frame.observed.map(a => [a.id, a.position]));
  let ellipses = 0;
  // Tracks: the positions the session received, up to the shown frame.
  const tracks = new Map();
  for (const f of frames.slice(Math.max(0, shown - 60), shown + 1))
    for (const a of f.observed) { if (!tracks.has(a.id)) tracks.set(a.id, []); tracks.get(a.id).push(a.position); }
  for (const [id, points] of tracks) if (now.has(id)) line(points, "#999", 1.5);
  for (const members of frame.groups || [])
    line(members.filter(m => now.has(m)).map(m => now.get(m)), "#555", 1, [4, 4]);
  for (const agent of frame.prediction.agents) {
    const start = now.get(agent.id);
    if (!start || !agent.trajectory) continue;
    const colour = agent.status === "planned" ? "#d62728" : colourOf(agent.id);
    for (const mode of agent.modes || [])
      line([start, ...mode.trajectory], colour, 1.2, [], 0.15 + 0.85 * mode.probability);
    line([start, ...agent.trajectory], colour, agent.status === "planned" ? 4 : 2);
    for (const k of ELLIPSE_STEPS) {
      if (!agent.covariance || !agent.covariance[k]) continue;
      line(ellipse(agent.trajectory[k], agent.covariance[k]), colour, 1, [2, 3], 0.8);
      ellipses += 1;
    }
    if (agent.goal) {
      const [gx, gy] = toScreen(agent.goal.position);
      context.strokeStyle = colour;
      context.lineWidth = 1.5;
      context.beginPath();
      context.moveTo(gx - 5, gy - 5); context.lineTo(gx + 5, gy + 5);
      context.moveTo(gx + 5, gy - 5); context.lineTo(gx - 5, gy + 5);
      context.stroke();
    }
  }
  for (const [id, position] of now) {
    const [sx, sy] = toScreen(position);
    context.fillStyle = id === selected ? "#000" : colourOf(id);
    context.beginPath();
    context.arc(sx, sy, id === selected ? 6 : 4, 0, 2 * Math.PI);
    context.fill();
  }
  const chosen = frame.prediction.agents.find(a => a.id === selected);
  if (chosen && chosen.forces && now.has(selected)) {
    // One scale for the five arrows, shown in the panel: the largest drawn 1.5 m long.
    const largest = Math.max(...FORCES.map(([name]) => Math.hypot(...chosen.forces[name][0])), 1e-6);
    const metresPerUnit = LONGEST_ARROW_M / largest;
    document.getElementById("scale").textContent = `arrows: 1 m per ${(1 / metresPerUnit).toFixed(3)} m/s²`;
    for (const [name, colour] of FORCES) arrow(now.get(selected), chosen.forces[name][0], colour, metresPerUnit);
  }
  canvas.dataset.people = String(now.size);
  canvas.dataset.ellipses = String(ellipses);
  canvas.dataset.frames = String(frames.length);
  document.getElementById("clock").textContent =
    `t = ${frame.prediction.timestamp.toFixed(1)} s (${shown + 1}/${frames.length})`;
  describe(frame);
}

function describe(frame) {
  const ids = frame.observed.map(a => a.id);
  if ([...personSelect.options].slice(1).map(o => o.value).join() !== ids.join()) {
    personSelect.length = 1;
    for (const id of ids) personSelect.add(new Option(id, id));
  }
  personSelect.value = ids.includes(selected) ? selected : "";
  const agent = frame.prediction.agents.find(a => a.id === selected);
  const forces = document.getElementById("forces");
  forces.replaceChildren();
  const modes = document.getElementById("modes");
  modes.replaceChildren();
  if (!agent) return;
  if (!agent.forces) {
    forces.append(Object.assign(document.createElement("li"),
      {textContent: agent.status === "planned" ? "planned: it follows its plan" : agent.needs || "warming up"}));
    return;
  }
  for (const [name, colour] of FORCES) {
    const [fx, fy] = agent.forces[name][0];
    const item = document.createElement("li");
    item.dataset.force = name;
    item.innerHTML = `<span class="swatch" style="background:${colour}"></span>${name}: ` +
      `(${fx.toFixed(2)}, ${fy.toFixed(2)}), |f| = ${Math.hypot(fx, fy).toFixed(2)}`;
    forces.append(item);
  }
  const futures = agent.modes || [{probability: 1, trajectory: agent.trajectory}];
  futures.forEach((m, i) => modes.append(Object.assign(document.createElement("li"),
    {textContent: `future ${i + 1}: p = ${m.probability.toFixed(2)}`})));
  if (agent.mode_remainder != null)
    modes.append(Object.assign(document.createElement("li"),
      {textContent: `the rest: p = ${agent.mode_remainder.toFixed(2)}`}));
}

function addFrame(frame) {
  frames.push(frame);
  if (frames.length > MAX_FRAMES) frames.shift();
  slider.max = String(frames.length - 1);
  if (live) { shown = frames.length - 1; slider.value = slider.max; }
  draw();
}

const RETRY_MS = 2000;  // a session that does not exist (yet) or ended: look again this often

function sleep(ms, signal) {
  return new Promise(resolve => {
    const timer = setTimeout(resolve, ms);
    signal.addEventListener("abort", () => { clearTimeout(timer); resolve(); }, {once: true});
  });
}

// One connection: the session's recent frames first, then each new one, until a `closed`
// event (deleted, expired, restarted) or the connection ends. Returns what to show then, or
// null to stop (an error another try will not mend).
async function follow(sessionId, headers, signal, status) {
  let response;
  try {
    response = await fetch(`/v1/sessions/${encodeURIComponent(sessionId)}/events`, {headers, signal});
  } catch (error) { return `no connection: ${error}`; }
  if (response.status === 404) return `no session ${sessionId} (yet): waiting for it…`;
  if (!response.ok) {
    const problem = await response.json().catch(() => ({}));
    status.textContent = `${response.status}: ${problem.detail || response.statusText}` +
      (response.status === 401 ? " (give the page an API key)" : "");
    return response.status === 429 || response.status === 503 ? status.textContent : null;
  }
  frames.length = 0; shown = -1; live = true;  // the stream sends the recent frames again
  status.textContent = `watching ${sessionId}`;
  const reader = response.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  for (;;) {
    const {value, done} = await reader.read().catch(() => ({done: true}));
    if (done) return "stream closed: reconnecting…";
    buffer += decoder.decode(value, {stream: true});
    let end;
    while ((end = buffer.indexOf("\n\n")) >= 0) {
      const lines = buffer.slice(0, end).split("\n");
      buffer = buffer.slice(end + 2);
      const event = (lines.find(l => l.startsWith("event: ")) || "event: snapshot").slice(7);
      const data = lines.filter(l => l.startsWith("data: ")).map(l => l.slice(6)).join("\n");
      if (!data) continue;
      if (event === "closed") {
        reader.cancel().catch(() => {});
        return `session ${sessionId} ${JSON.parse(data).reason}: waiting for it…`;
      }
      addFrame(JSON.parse(data));
    }
  }
}

async function watch(sessionId, key) {
  if (abort) abort.abort();
  abort = new AbortController();
  const signal = abort.signal;
  frames.length = 0; shown = -1; view = null; live = true; userView = false;
  draw();
  const status = document.getElementById("status");
  status.textContent = "connecting…";
  history.replaceState(null, "", `/viewer/sessions/${encodeURIComponent(sessionId)}${location.hash}`);
  const headers = key ? {Authorization: `Bearer ${key}`} : {};
  while (!signal.aborted) {
    const then = await follow(sessionId, headers, signal, status);
    if (then === null || signal.aborted) return;
    status.textContent = then;
    await sleep(RETRY_MS, signal);
  }
}

canvas.addEventListener("wheel", event => {
  if (!view) return;
  event.preventDefault();
  const [wx, wy] = toWorld(event.offsetX, event.offsetY);
  userView = true;
  view.scale *= event.deltaY < 0 ? 1.15 : 1 / 1.15;
  view.x0 = wx - event.offsetX / view.scale;
  view.y0 = wy + event.offsetY / view.scale;
  draw();
}, {passive: false});
let drag = null;
canvas.addEventListener("mousedown", e => { drag = {x: e.offsetX, y: e.offsetY, moved: false}; });
canvas.addEventListener("mousemove", e => {
  if (!drag || !view) return;
  const dx = e.offsetX - drag.x, dy = e.offsetY - drag.y;
  if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = userView = true;
  view.x0 -= dx / view.scale; view.y0 += dy / view.scale;
  drag.x = e.offsetX; drag.y = e.offsetY;
  draw();
});
canvas.addEventListener("mouseup", e => {
  if (drag && !drag.moved && shown >= 0 && view) {
    const [wx, wy] = toWorld(e.offsetX, e.offsetY);
    let best = "", bestDistance = 12 / view.scale;
    for (const a of frames[shown].observed) {
      const d = Math.hypot(a.position[0] - wx, a.position[1] - wy);
      if (d < bestDistance) { best = a.id; bestDistance = d; }
    }
    selected = best;
    draw();
  }
  drag = null;
});
personSelect.addEventListener("change", () => { selected = personSelect.value; draw(); });
slider.addEventListener("input", () => { shown = Number(slider.value); live = shown === frames.length - 1; draw(); });
document.getElementById("live").addEventListener("click", () => {
  live = true; userView = false; shown = frames.length - 1; slider.value = slider.max; draw();
});
window.addEventListener("resize", draw);
document.getElementById("watch").addEventListener("click", () => {
  const sessionId = document.getElementById("session").value.trim();
  const key = document.getElementById("key").value.trim();
  if (key) sessionStorage.setItem("sfmgnet-key", key);
  if (sessionId) watch(sessionId, key);
});

const fromPath = location.pathname.match(/^\/viewer\/sessions\/([^/]+)$/);
const fromHash = new URLSearchParams(location.hash.slice(1)).get("key");
const key = fromHash || sessionStorage.getItem("sfmgnet-key") || "";
document.getElementById("key").value = key;
if (fromPath) {
  const sessionId = decodeURIComponent(fromPath[1]);
  document.getElementById("session").value = sessionId;
  watch(sessionId, key);
}

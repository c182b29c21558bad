// The Corral station page: a local metric map (metres east/north of the station's
// reference point, no tiles), the spill drawn by mouse or touch, the plan, the boats,
// booms and oil, the timeline, the commands, and the camera views. Plain JS, no build.
"use strict";

const $ = (s) => document.querySelector(s);
const corral = window.corral = {
  state: null, truth: null, spill: null, shoreline: [], events: [], authed: false, who: null,
  hello: null, results: [], refused: [],
};
const stats = window.corralStats = {
  t0: performance.now(), states: 0, renders: 0, renderMsMax: 0, renderMsSum: 0,
  boatUpdates: {}, lastPos: {}, lastStateMs: null, maxGapMs: 0, gapsOver500ms: 0,
};

// ------------------------------------------------------------------ the connection
let ws = null, nextId = 1, backoff = 500;
const pending = new Map();

function readToken() {
  const m = location.hash.match(/token=([^&]+)/);
  if (m) {
    sessionStorage.setItem("corral-token", decodeURIComponent(m[1]));
    history.replaceState(null, "", location.pathname + location.search);
  }
  return sessionStorage.getItem("corral-token") || "";
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(`${proto}//${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    backoff = 500;
    setPill("#conn", "online", "ok");
    const token = readToken();
    if (token) sendAuth(token);
  };
  ws.onclose = () => {
    setPill("#conn", "offline", "bad");
    corral.authed = false;
    setPill("#who", "not signed in", "bad");
    setTimeout(connect, backoff);
    backoff = Math.min(backoff * 2, 8000);
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") return onFrame(new Uint8Array(ev.data));
    const msg = JSON.parse(ev.data);
    const h = handlers[msg.type];
    if (h) h(msg);
  };
}

function sendAuth(token) {
  const operator = $("#operator").value || localStorage.getItem("corral-operator") || "operator";
  ws.send(JSON.stringify({ type: "auth", token, operator }));
}

function send(command, args = {}, confirmed = false) {
  if (!ws || ws.readyState !== WebSocket.OPEN) return status("not connected", "bad");
  const id = nextId++;
  pending.set(id, command);
  ws.send(JSON.stringify({ type: "command", id, command, args, confirmed }));
  status(`${command}: sent…`);
  return id;
}

const handlers = {
  hello(m) {
    corral.hello = m;
    if (!m.commands_open) {
      status("this station is driven by another program: the page only watches");
      document.querySelectorAll("#commands button").forEach((b) => { b.disabled = true; });
    }
  },
  auth(m) {
    corral.authed = m.ok; corral.who = m.who;
    setPill("#who", m.ok ? m.who : "wrong token", m.ok ? "ok" : "bad");
    if (!m.ok) sessionStorage.removeItem("corral-token");
  },
  history(m) { corral.events = m.events.slice(); renderTimeline(true); },
  event(m) { corral.events.push(m.event); addTimeline(m.event); },
  state(m) { onState(m); },
  truth(m) { corral.truth = m; scheduleDraw(); },
  result(m) {
    pending.delete(m.id); corral.results.push(m);
    status(`${m.command}: ${m.text}`, m.ok ? "ok" : "bad");
  },
  refused(m) {
    pending.delete(m.id); corral.refused.push(m);
    status(`${m.command || "message"} refused: ${m.reason}`, "bad");
  },
};

function setPill(sel, text, cls) { const e = $(sel); e.textContent = text; e.className = "pill " + (cls || ""); }
function status(text, cls) { const e = $("#status"); e.textContent = text; e.className = cls || ""; }

// ------------------------------------------------------------------ the picture
let fitted = false, lastPlanKey = "";
function onState(m) {
  corral.state = m;
  stats.states++;
  const now = performance.now();
  if (stats.lastStateMs !== null) {
    const gap = now - stats.lastStateMs;
    stats.maxGapMs = Math.max(stats.maxGapMs, gap);
    if (gap > 500) stats.gapsOver500ms++;
  }
  stats.lastStateMs = now;
  for (const b of m.boats) {
    const key = b.en_m ? b.en_m.join(",") : "";
    if (stats.lastPos[b.system_id] !== key) {
      stats.lastPos[b.system_id] = key;
      stats.boatUpdates[b.system_id] = (stats.boatUpdates[b.system_id] || 0) + 1;
    }
  }
  $("#clock").textContent = `t = ${m.t_s.toFixed(0)} s` + (m.busy ? ` · running ${m.busy}` : "") + (m.queued ? ` · ${m.queued} queued` : "");
  const f = m.formation;
  if (!f) setPill("#formation", m.plan ? "planned" : "no formation", "");
  else if (f.ring_closed_s !== null) setPill("#formation", "RING CLOSED", "ok");
  else if (f.failure) setPill("#formation", "STOPPED: " + f.failure, "bad");
  else if (f.started_s !== null) setPill("#formation", `forming · docks ${f.dockings.succeeded}/${f.dockings.tried}`, "warn");
  else setPill("#formation", "uploaded, not started", "");
  renderBoats(m.boats);
  if (!fitted && m.boats.some((b) => b.en_m)) { fitView(); fitted = true; }
  const planKey = m.plan ? m.plan.note + m.plan.order.join(",") : "";
  if (planKey && planKey !== lastPlanKey) fitView(); // a new plan: show all of it
  lastPlanKey = planKey;
  scheduleDraw();
}

const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
const colour = (sid) => COLOURS[sid % 10];

const rows = new Map();
function renderBoats(boats) {
  const body = $("#boats tbody");
  const seen = new Set();
  for (const b of boats) {
    seen.add(b.system_id);
    let tr = rows.get(b.system_id);
    if (!tr) {
      tr = document.createElement("tr");
      tr.dataset.sid = b.system_id;
      tr.innerHTML = "<td></td>".repeat(9) + `<td><button class="cam" title="camera view">cam</button></td>`;
      tr.querySelector(".cam").onclick = () => toggleCamera(b.system_id);
      rows.set(b.system_id, tr);
      const after = [...body.children].find((r) => +r.dataset.sid > b.system_id);
      body.insertBefore(tr, after || null);
    }
    const c = b.chain;
    const cells = [
      `<span class="swatch c${b.system_id % 10}"></span>${b.system_id}`,
      b.mode + (b.armed ? " ⚡" : ""),
      b.heading_deg === null ? "–" : `${b.heading_deg.toFixed(0)}°`,
      b.battery_pct === null ? "–" : `${b.battery_pct} %`,
      b.lost ? "LOST" : `${(100 * b.link_quality).toFixed(0)} %`,
      b.step,
      c ? c.state + (c.partner ? ` ↔ ${c.partner}` : "") + (c.progress ? ` ${c.progress} %` : "") : "–",
      b.loop,
      b.range_m === null ? "–" : `${b.range_m.toFixed(1)} m`,
    ];
    for (let i = 0; i < cells.length; i++) {
      const td = tr.children[i];
      if (td.dataset.v !== cells[i]) { td.dataset.v = cells[i]; td.innerHTML = cells[i]; }
    }
    tr.className = b.lost ? "lost" : "";
  }
  for (const [sid, tr] of rows) if (!seen.has(sid)) { tr.remove(); rows.delete(sid); }
}

// ------------------------------------------------------------------ the timeline
const SEVERITY_CLASS = (s) => (s <= 2 ? "crit" : s <= 4 ? "warn" : "");
function timelineItem(e) {
  const li = document.createElement("li");
  li.textContent = `[${e.t_s.toFixed(1)} s] ${e.text}`;
  li.className = SEVERITY_CLASS(e.severity) + (e.kind === "station" ? " station" : "");
  li.dataset.kind = e.kind;
  return li;
}
function renderTimeline() {
  const ol = $("#timeline"); ol.textContent = "";
  for (const e of corral.events.slice(-300)) ol.prepend(timelineItem(e));
}
function addTimeline(e) {
  const ol = $("#timeline"); ol.prepend(timelineItem(e));
  while (ol.children.length > 300) ol.lastChild.remove();
}

// ------------------------------------------------------------------ the map
const canvas = $("#map"), ctx = canvas.getContext("2d");
const view = corral.view = { e: 0, n: 0, pxPerM: 4 };
function resize() {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(1, Math.round(r.width * dpr));
  canvas.height = Math.max(1, Math.round(r.height * dpr));
  scheduleDraw();
}
const W = () => canvas.width / (window.devicePixelRatio || 1);
const H = () => canvas.height / (window.devicePixelRatio || 1);
const toPx = (e, n) => [W() / 2 + (e - view.e) * view.pxPerM, H() / 2 - (n - view.n) * view.pxPerM];
const toEn = (x, y) => [view.e + (x - W() / 2) / view.pxPerM, view.n - (y - H() / 2) / view.pxPerM];

function everything() {
  const pts = [];
  const s = corral.state;
  if (s) {
    for (const b of s.boats) if (b.en_m) pts.push(b.en_m);
    if (s.plan) { pts.push(...Object.values(s.plan.stations), ...s.plan.region); }
  }
  pts.push(...spillOutline());
  return pts;
}
function fitView() {
  const pts = everything();
  if (!pts.length) return;
  const es = pts.map((p) => p[0]), ns = pts.map((p) => p[1]);
  const e0 = Math.min(...es), e1 = Math.max(...es), n0 = Math.min(...ns), n1 = Math.max(...ns);
  view.e = (e0 + e1) / 2; view.n = (n0 + n1) / 2;
  const span = Math.max(e1 - e0, n1 - n0, 20) * 1.3;
  view.pxPerM = Math.min(W(), H()) / span;
  scheduleDraw();
}

let drawQueued = false;
function scheduleDraw() { if (!drawQueued) { drawQueued = true; requestAnimationFrame(draw); } }

function niceStep(m) { const p = 10 ** Math.floor(Math.log10(m)); for (const k of [1, 2, 5, 10]) if (k * p >= m) return k * p; return 10 * p; }

function draw() {
  drawQueued = false;
  const t0 = performance.now();
  const dpr = window.devicePixelRatio || 1;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, W(), H());
  drawGrid();
  drawShoreline();
  const s = corral.state, t = corral.truth;
  if (s && s.plan) drawPlan(s.plan);
  drawSpill();
  if (t) drawTruth(t);
  if (s) for (const b of s.boats) if (b.en_m) drawBoat(b);
  if (!s || !s.reference) { ctx.fillStyle = "#345"; ctx.fillText("waiting for a boat to fix the reference point…", 12, 20); }
  const dt = performance.now() - t0;
  stats.renders++; stats.renderMsSum += dt; stats.renderMsMax = Math.max(stats.renderMsMax, dt);
}

function drawGrid() {
  const step = niceStep(80 / view.pxPerM);
  const [e0, n1] = toEn(0, 0), [e1, n0] = toEn(W(), H());
  ctx.lineWidth = 1; ctx.strokeStyle = "#c4dbe9"; ctx.fillStyle = "#58a"; ctx.font = "11px system-ui";
  ctx.beginPath();
  for (let e = Math.ceil(e0 / step) * step; e <= e1; e += step) { const [x] = toPx(e, 0); ctx.moveTo(x, 0); ctx.lineTo(x, H()); }
  for (let n = Math.ceil(n0 / step) * step; n <= n1; n += step) { const [, y] = toPx(0, n); ctx.moveTo(0, y); ctx.lineTo(W(), y); }
  ctx.stroke();
  // scale bar and north arrow
  const bar = step * view.pxPerM;
  ctx.strokeStyle = "#123"; ctx.lineWidth = 3;
  ctx.beginPath(); ctx.moveTo(W() - 20 - bar, H() - 20); ctx.lineTo(W() - 20, H() - 20); ctx.stroke();
  ctx.fillStyle = "#123"; ctx.fillText(`${step} m`, W() - 20 - bar, H() - 26);
  ctx.fillText("N ↑", W() - 34, 16);
}

function poly(points, close) {
  ctx.beginPath();
  points.forEach((p, i) => { const [x, y] = toPx(p[0], p[1]); if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
  if (close) ctx.closePath();
}

function drawShoreline() {
  ctx.strokeStyle = "#5b7f3a"; ctx.lineWidth = 3;
  for (const l of corral.shoreline) { poly(l, false); ctx.stroke(); }
}

function drawPlan(p) {
  if (p.region.length) { poly(p.region, true); ctx.fillStyle = "#6a4a2a22"; ctx.fill(); ctx.strokeStyle = "#6a4a2a"; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]); ctx.stroke(); ctx.setLineDash([]); }
  const st = p.order.map((sid) => p.stations[String(sid)]).filter(Boolean);
  if (st.length > 1) { // the docking order: 0 -> 1 -> ... -> N-1 -> back to 0 (the ring's last gap)
    poly(st, false); ctx.strokeStyle = "#999"; ctx.lineWidth = 1; ctx.stroke();
    const a = st[st.length - 1], b = st[0];
    poly([a, b], false); ctx.setLineDash([2, 4]); ctx.stroke(); ctx.setLineDash([]);
  }
  p.order.forEach((sid, k) => {
    const q = p.stations[String(sid)]; if (!q) return;
    const [x, y] = toPx(q[0], q[1]);
    ctx.beginPath(); ctx.arc(x, y, 7, 0, 2 * Math.PI); ctx.fillStyle = "#fff"; ctx.fill();
    ctx.strokeStyle = colour(sid); ctx.lineWidth = 2; ctx.stroke();
    ctx.fillStyle = "#123"; ctx.font = "10px system-ui"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.fillText(String(k), x, y); ctx.textAlign = "start"; ctx.textBaseline = "alphabetic";
    ctx.fillText(`#${k} → boat ${sid}`, x + 9, y - 8);
  });
}

function drawTruth(t) {
  ctx.fillStyle = "#2b2b2b99";
  for (const p of t.oil) { const [x, y] = toPx(p[0], p[1]); ctx.fillRect(x - 1.2, y - 1.2, 2.4, 2.4); }
  ctx.strokeStyle = "#e8a000"; ctx.lineWidth = 3;
  for (const b of t.booms) if (b.points.length > 1) { poly(b.points, false); ctx.stroke(); }
  if (t.contained_fraction !== null && t.contained_fraction !== undefined) {
    ctx.fillStyle = "#123"; ctx.font = "12px system-ui";
    ctx.fillText(`oil inside the ring (simulator's ground truth): ${(100 * t.contained_fraction).toFixed(0)} %${t.ring_closed ? "" : " (ring open)"}`, 12, 20);
  }
}

function drawBoat(b) {
  const [x, y] = toPx(b.en_m[0], b.en_m[1]);
  const h = ((b.heading_deg ?? 0) * Math.PI) / 180;
  const L = Math.max(9, 1.2 * view.pxPerM);
  ctx.save(); ctx.translate(x, y); ctx.rotate(h);
  ctx.beginPath(); ctx.moveTo(0, -L); ctx.lineTo(L * 0.5, L * 0.6); ctx.lineTo(-L * 0.5, L * 0.6); ctx.closePath();
  ctx.fillStyle = b.lost ? "#aaa" : colour(b.system_id); ctx.fill();
  ctx.strokeStyle = b.armed ? "#000" : "#fff"; ctx.lineWidth = 1.5; ctx.stroke();
  ctx.restore();
  ctx.fillStyle = "#123"; ctx.font = "11px system-ui";
  const c = b.chain ? ` ${b.chain.state}` : "";
  ctx.fillText(`${b.system_id} ${b.mode}${c}`, x + L * 0.7, y + 4);
}

// ------------------------------------------------------------------ the spill
function circlePoints(c, k = 64) {
  const out = [];
  for (let i = 0; i < k; i++) { const a = (2 * Math.PI * i) / k; out.push([c.east_m + c.radius_m * Math.cos(a), c.north_m + c.radius_m * Math.sin(a)]); }
  return out;
}
function spillOutline() {
  const s = corral.spill;
  if (!s) return draft ? draftOutline() : [];
  if (s.kind === "circle") return circlePoints(s);
  if (s.kind === "polygon") return s.points_en_m;
  return s.preview || [];
}
function draftOutline() {
  if (!draft) return [];
  if (draft.kind === "circle") return circlePoints(draft);
  return draft.points;
}
function drawSpill() {
  const pts = corral.spill ? spillOutline() : draftOutline();
  if (!pts.length) return;
  poly(pts, !draft || draft.kind !== "polygon");
  ctx.fillStyle = "#30303033"; ctx.fill(); ctx.strokeStyle = "#222"; ctx.lineWidth = 2; ctx.stroke();
  if (draft && draft.kind === "polygon") for (const p of draft.points) { const [x, y] = toPx(p[0], p[1]); ctx.fillStyle = "#222"; ctx.fillRect(x - 3, y - 3, 6, 6); }
}

// GeoJSON in lat/lon -> metres round the reference for the preview only (an equirectangular
// tangent plane with WGS84's radii); the plan itself is made from the document, exactly.
function llToEn(lat, lon) {
  const [lat0, lon0] = corral.state.reference;
  const a = 6378137, e2 = 6.69437999014e-3, p = (lat0 * Math.PI) / 180;
  const w = Math.sqrt(1 - e2 * Math.sin(p) ** 2);
  const M = (a * (1 - e2)) / w ** 3, N = a / w;
  return [((lon - lon0) * Math.PI / 180) * N * Math.cos(p), ((lat - lat0) * Math.PI / 180) * M];
}
// A GeoJSON file: its first Polygon (or Point with properties.radius_m) is the spill; its
// LineStrings, and anything with properties.role "shoreline", are the shoreline, drawn as
// a background. The planner gets the spill's Feature alone.
function features(doc) {
  if (doc.type === "FeatureCollection") return doc.features || [];
  if (doc.type === "Feature") return [doc];
  return [{ type: "Feature", properties: {}, geometry: doc }];
}
const isShore = (f) => (f.properties || {}).role === "shoreline" || /LineString$/.test((f.geometry || {}).type || "");
function geojsonParts(doc) {
  const fs = features(doc);
  const region = fs.find((f) => !isShore(f) && f.geometry && (f.geometry.type === "Polygon" || (f.geometry.type === "Point" && (f.properties || {}).radius_m)));
  const shore = [];
  for (const f of fs.filter(isShore)) {
    const g = f.geometry || {};
    const lines = g.type === "LineString" ? [g.coordinates] : g.type === "MultiLineString" ? g.coordinates : g.type === "Polygon" ? g.coordinates : [];
    for (const l of lines) shore.push(l.map(([lon, lat]) => llToEn(lat, lon)));
  }
  return { region, shore };
}
function regionPreview(f) {
  const g = f.geometry, props = f.properties || {};
  if (g.type === "Polygon") return g.coordinates[0].map(([lon, lat]) => llToEn(lat, lon));
  const [e, n] = llToEn(g.coordinates[1], g.coordinates[0]);
  return circlePoints({ east_m: e, north_m: n, radius_m: +props.radius_m });
}
$("#geojson").onchange = async (ev) => {
  const f = ev.target.files[0]; if (!f) return;
  try {
    if (!corral.state || !corral.state.reference) throw new Error("no reference point yet");
    const { region, shore } = geojsonParts(JSON.parse(await f.text()));
    if (shore.length) corral.shoreline = shore;
    if (region) {
      const name = (region.properties || {}).name || f.name.replace(/\.(geo)?json$/, "");
      corral.spill = { kind: "geojson", name, doc: region, preview: regionPreview(region) };
    } else if (!shore.length) throw new Error("no Polygon, circle (Point with properties.radius_m) or shoreline in it");
    status(`${f.name}: ${region ? "spill" : ""}${region && shore.length ? " and " : ""}${shore.length ? "shoreline" : ""} loaded`, "ok");
    fitView();
  } catch (e) { status(`${f.name}: ${e.message}`, "bad"); }
  ev.target.value = "";
};

// ------------------------------------------------------------------ drawing tools (pointer events: mouse, pen and touch)
let tool = "pan", draft = null;
const pointers = new Map();
let pinch = null;
document.querySelectorAll("#drawtools [data-tool]").forEach((b) => b.onclick = () => setTool(b.dataset.tool));
function setTool(t) {
  tool = t; draft = null;
  document.querySelectorAll("#drawtools [data-tool]").forEach((b) => b.classList.toggle("on", b.dataset.tool === t));
  $("#hint").textContent = { pan: "drag to move · wheel / pinch to zoom", band: "drag a rubber band round the spill", polygon: "click the corners · double-click or click the first corner to close · Esc cancels", circle: "press at the centre, drag to the edge" }[t];
  scheduleDraw();
}
const evPx = (ev) => { const r = canvas.getBoundingClientRect(); return [ev.clientX - r.left, ev.clientY - r.top]; };

canvas.addEventListener("pointerdown", (ev) => {
  canvas.setPointerCapture(ev.pointerId);
  const [x, y] = evPx(ev);
  pointers.set(ev.pointerId, [x, y]);
  if (pointers.size === 2) { const [a, b] = [...pointers.values()]; pinch = { d: Math.hypot(a[0] - b[0], a[1] - b[1]), s: view.pxPerM }; draft = tool === "polygon" ? draft : null; return; }
  const [e, n] = toEn(x, y);
  if (tool === "band") draft = { kind: "band", start: [e, n], points: [[e, n], [e, n], [e, n], [e, n]] };
  else if (tool === "circle") draft = { kind: "circle", east_m: e, north_m: n, radius_m: 0 };
  else if (tool === "polygon") {
    if (!draft) draft = { kind: "polygon", points: [] };
    const first = draft.points[0];
    if (first && draft.points.length >= 3) { const [fx, fy] = toPx(first[0], first[1]); if (Math.hypot(fx - x, fy - y) < 12) return finishPolygon(); }
    draft.points.push([e, n]);
  } else draft = { kind: "pan", last: [x, y] };
  scheduleDraw();
});
canvas.addEventListener("pointermove", (ev) => {
  if (!pointers.has(ev.pointerId)) return;
  const [x, y] = evPx(ev);
  pointers.set(ev.pointerId, [x, y]);
  if (pinch && pointers.size === 2) { const [a, b] = [...pointers.values()]; view.pxPerM = Math.max(0.01, pinch.s * Math.hypot(a[0] - b[0], a[1] - b[1]) / Math.max(1, pinch.d)); return scheduleDraw(); }
  if (!draft) return;
  const [e, n] = toEn(x, y);
  if (draft.kind === "band") { const [e0, n0] = draft.start; draft.points = [[e0, n0], [e, n0], [e, n], [e0, n]]; }
  else if (draft.kind === "circle") draft.radius_m = Math.hypot(e - draft.east_m, n - draft.north_m);
  else if (draft.kind === "pan") { view.e -= (x - draft.last[0]) / view.pxPerM; view.n += (y - draft.last[1]) / view.pxPerM; draft.last = [x, y]; }
  scheduleDraw();
});
function pointerEnd(ev) {
  pointers.delete(ev.pointerId);
  if (pinch) { if (pointers.size < 2) pinch = null; return; }
  if (!draft) return;
  if (draft.kind === "band") {
    const [a, , c] = draft.points;
    if (Math.abs(c[0] - a[0]) > 0.2 && Math.abs(c[1] - a[1]) > 0.2) corral.spill = { kind: "polygon", name: "rubber band", points_en_m: draft.points };
    draft = null;
  } else if (draft.kind === "circle") {
    if (draft.radius_m > 0.2) corral.spill = { kind: "circle", name: "circle", east_m: draft.east_m, north_m: draft.north_m, radius_m: draft.radius_m };
    draft = null;
  } else if (draft.kind === "pan") draft = null;
  if (corral.spill && !draft) status(`spill: ${describeSpill()}`, "ok");
  scheduleDraw();
}
canvas.addEventListener("pointerup", pointerEnd);
canvas.addEventListener("pointercancel", pointerEnd);
canvas.addEventListener("dblclick", () => { if (draft && draft.kind === "polygon") finishPolygon(); });
document.addEventListener("keydown", (ev) => {
  if (ev.key === "Escape") { draft = null; scheduleDraw(); }
  if (ev.key === "Enter" && draft && draft.kind === "polygon") finishPolygon();
});
function finishPolygon() {
  const pts = draft.points.filter((p, i, a) => i === 0 || Math.hypot(p[0] - a[i - 1][0], p[1] - a[i - 1][1]) > 0.05);
  draft = null;
  if (pts.length >= 3) { corral.spill = { kind: "polygon", name: "polygon", points_en_m: pts }; status(`spill: ${describeSpill()}`, "ok"); }
  else status("a polygon needs three corners", "bad");
  scheduleDraw();
}
canvas.addEventListener("wheel", (ev) => {
  ev.preventDefault();
  const [x, y] = evPx(ev), [e, n] = toEn(x, y);
  view.pxPerM *= Math.exp(-ev.deltaY * 0.0015);
  const [e2, n2] = toEn(x, y); view.e += e - e2; view.n += n - n2;
  scheduleDraw();
}, { passive: false });
function describeSpill() {
  const s = corral.spill;
  if (s.kind === "circle") return `circle r = ${s.radius_m.toFixed(1)} m at (${s.east_m.toFixed(1)} E, ${s.north_m.toFixed(1)} N)`;
  if (s.kind === "polygon") return `${s.name}, ${s.points_en_m.length} corners`;
  return `GeoJSON ${s.name}`;
}
$("#btn-clear").onclick = () => { corral.spill = null; draft = null; scheduleDraw(); };
$("#btn-fit").onclick = fitView;

// ------------------------------------------------------------------ commands
const CONFIRM_TEXT = {
  arm: "Arm the boats? Their thrusters go live.",
  auto: "Put the boats in AUTO? Each sails to its station.",
  start: "Start the chain formation? The boats begin docking.",
  resume: "Resume the boats' missions (AUTO)?",
  recall: "Recall every boat (RTL)? The formation is abandoned.",
};
function confirmDialog(text) {
  const d = $("#confirm");
  $("#confirm-text").textContent = text;
  return new Promise((resolve) => { d.onclose = () => resolve(d.returnValue === "ok"); d.returnValue = ""; d.showModal(); });
}
function commandArgs(cmd) {
  if (cmd !== "plan") return {};
  const s = corral.spill;
  if (!s) throw new Error("draw the spill first (rubber band, polygon, circle) or load GeoJSON");
  const spill = s.kind === "geojson" ? { kind: "geojson", name: s.name, doc: s.doc } : s;
  const cur = $("#current").value;
  return { spill, boom_length_m: +$("#boom").value, current_toward_deg: cur === "" ? null : +cur };
}
document.querySelectorAll("#commands [data-cmd]").forEach((b) => b.onclick = async () => {
  const cmd = b.dataset.cmd;
  let args;
  try { args = commandArgs(cmd); } catch (e) { return status(e.message, "bad"); }
  const dangerous = (corral.hello?.dangerous || Object.keys(CONFIRM_TEXT)).includes(cmd);
  if (dangerous && !(await confirmDialog(CONFIRM_TEXT[cmd] || `${cmd}?`))) return status(`${cmd}: cancelled`);
  send(cmd, args, dangerous);
});
$("#auth").onsubmit = (ev) => {
  ev.preventDefault();
  const token = $("#token").value.trim();
  localStorage.setItem("corral-operator", $("#operator").value);
  if (token) { sessionStorage.setItem("corral-token", token); sendAuth(token); $("#token").value = ""; }
};
$("#operator").value = localStorage.getItem("corral-operator") || "";

// ------------------------------------------------------------------ camera views
const cams = new Map();
function toggleCamera(sid) {
  if (cams.has(sid)) { const c = cams.get(sid); clearInterval(c.timer); c.el.remove(); cams.delete(sid); send("camera", { system_id: sid, on: false }); return; }
  const el = document.createElement("div");
  el.className = "camera"; el.dataset.sid = sid;
  el.innerHTML = `<canvas width="320" height="240"></canvas><div class="cap">boat ${sid}: waiting…</div>`;
  $("#cameras").append(el);
  cams.set(sid, { el, frames: 0, timer: setInterval(() => captionCamera(sid), 500) });
  send("camera", { system_id: sid, on: true });
}
function captionCamera(sid) {
  const c = cams.get(sid); if (!c || !corral.state) return;
  const b = corral.state.boats.find((x) => x.system_id === sid) || {};
  const info = (corral.state.cameras || {})[String(sid)] || {};
  let text = `boat ${sid} · loop ${b.loop ?? "–"} · range ${b.range_m == null ? "–" : b.range_m.toFixed(1) + " m"} · white: detector, red: tracker`;
  if (info.answer && info.answer !== "ACCEPTED") text += ` · camera: ${info.answer}`;
  else if (!info.frames_reachable) text += " · no picture over MAVLink (range and loop only)";
  c.el.querySelector(".cap").textContent = text;
}
async function onFrame(bytes) {
  if (bytes[0] !== 74) return; // "J": a JPEG for boat bytes[1]
  const c = cams.get(bytes[1]); if (!c) return;
  const bmp = await createImageBitmap(new Blob([bytes.subarray(2)], { type: "image/jpeg" }));
  const cv = c.el.querySelector("canvas");
  cv.width = bmp.width; cv.height = bmp.height;
  cv.getContext("2d").drawImage(bmp, 0, 0);
  c.frames++; c.el.dataset.frames = c.frames;
}

// ------------------------------------------------------------------ go
window.addEventListener("resize", resize);
new ResizeObserver(resize).observe($("#mapwrap")); // the panels around the map change size too
setTool("pan");
resize();
connect();

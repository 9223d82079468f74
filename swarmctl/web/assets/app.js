// swarmctl live map: plain JavaScript, no library (the page must work with no internet and
// ship inside the Python package; one SVG, updated in place once per animation frame, draws
// 100 vehicles and their links well within a frame, so a drawing library buys nothing).
// Snapshots (schema swarmctl.live/1) arrive as server-sent events on /events.
"use strict";

const SVGNS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);
const HISTORY_MAX = 1200;

const state = {
  snap: null, dirty: false, view: null,
  history: { t_s: [], lambda2: [], pair: [], obstacle: [], link: [] },
  fullHistory: false,                       // a replay: the whole run's series, a cursor
  stats: { snapshots: 0, frames: 0, t0: performance.now(), snapRate: 0, fps: 0,
           renderMs: 0, renderMsMax: 0, renderMsSum: 0, total: 0 },
  pools: { vehicles: new Map(), links: new Map(), obstacles: new Map(), targets: new Map(),
           routes: new Map(), rows: new Map() },
};
window.liveStats = state.stats;

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}

function fmt(x, nd = 2) { return x === null || x === undefined ? "–" : Number(x).toFixed(nd); }
function pct(x) { return x === null || x === undefined ? "–" : (100 * x).toFixed(0) + " %"; }

// ------------------------------------------------------------------ data in
function connect() {
  const es = new EventSource("events");
  es.addEventListener("open", () => setConn("open"));
  es.addEventListener("error", () => setConn(es.readyState === 2 ? "closed" : "connecting"));
  es.addEventListener("snapshot", (ev) => {
    let snap;
    try { snap = JSON.parse(ev.data); } catch (e) { return; }
    if (!snap || snap.schema !== "swarmctl.live/1") return;
    onSnapshot(snap);
  });
}

function setConn(s) { const c = $("connection"); c.dataset.state = s; c.textContent = s; }

function onSnapshot(snap) {
  const first = state.snap === null;
  const replay = !!snap.replay;
  if (replay !== state.fullHistory || first) {
    state.fullHistory = replay;
    loadHistory();
  }
  if (!replay) appendHistory(snap);
  state.snap = snap;
  state.stats.snapshots += 1;
  if (!state.dirty) { state.dirty = true; requestAnimationFrame(render); }
}

function loadHistory() {
  fetch("api/history").then((r) => r.json()).then((h) => {
    if (h && Array.isArray(h.t_s)) state.history = h;
    state.dirty = true; requestAnimationFrame(render);
  }).catch(() => {});
}

function appendHistory(snap) {
  const h = state.history, hh = snap.health || {};
  const t = snap.t_s;
  if (t === null || t === undefined) return;
  const n = h.t_s.length;
  if (n && t < h.t_s[n - 1]) { for (const k in h) h[k].length = 0; }
  else if (n && t === h.t_s[n - 1]) return;
  h.t_s.push(t); h.lambda2.push(hh.lambda2);
  h.pair.push((hh.min_pair || {}).margin); h.obstacle.push((hh.min_obstacle || {}).margin);
  h.link.push((hh.max_link || {}).margin);
  if (h.t_s.length > HISTORY_MAX) for (const k in h) h[k].splice(0, h[k].length - HISTORY_MAX);
}

// ------------------------------------------------------------------ view
// the map fits the swarm and the obstacles within Delta of it; one farther away (a scenario
// obstacle 350 m off) would shrink the swarm to one dot: it is drawn at the map's edge instead
function fitView(snap, w, h) {
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const grow = (x, y, r) => { x0 = Math.min(x0, x - r); x1 = Math.max(x1, x + r);
                              y0 = Math.min(y0, y - r); y1 = Math.max(y1, y + r); };
  const d = snap.limits.delta_m || 1;
  for (const v of snap.vehicles) if (v.p_enu_m[0] !== null) grow(v.p_enu_m[0], v.p_enu_m[1], d);
  const swarm = isFinite(x0) ? [x0, x1, y0, y1] : null;
  const near = snap.limits.Delta_m || 50;
  for (const o of snap.obstacles) {
    if (o.p_enu_m[0] === null) continue;
    const [ox, oy] = o.p_enu_m, r = (o.radius_m || 0) + (snap.limits.delta_o_m || 0);
    if (swarm && Math.max(swarm[0] - ox, ox - swarm[1], swarm[2] - oy, oy - swarm[3]) > near + r)
      continue;
    grow(ox, oy, r);
  }
  if (!isFinite(x0)) { x0 = -10; x1 = 10; y0 = -10; y1 = 10; }
  const pad = 0.08, span = Math.max(x1 - x0, y1 - y0, 4 * d);
  const s = Math.min(w / ((x1 - x0 || span) * (1 + 2 * pad)), h / ((y1 - y0 || span) * (1 + 2 * pad)));
  const want = { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, s: Math.min(s, w / (span * (1 + 2 * pad)) * 4) };
  const v = state.view;
  // zoom out at once (nothing leaves the map), in and pan gently (no jitter)
  if (!v || want.s < v.s) { state.view = want; return want; }
  const a = 0.15;
  state.view = { cx: v.cx + a * (want.cx - v.cx), cy: v.cy + a * (want.cy - v.cy), s: v.s + a * (want.s - v.s) };
  return state.view;
}

function marginColour(m, alertFrac) {
  if (m === null || m === undefined) return "#888";
  if (m < alertFrac) return "#d62f2f";
  if (m < 0.3) return "#e39b16";
  return "#2e9d4b";
}

function niceLength(x) {
  const p = Math.pow(10, Math.floor(Math.log10(x)));
  for (const k of [5, 2, 1]) if (k * p <= x) return k * p;
  return p;
}

// write an attribute only when its text changes (most of a frame's cost is setAttribute;
// coordinates rounded to 0.1 px, so a vehicle at rest costs nothing)
function r1(x) { return Math.round(x * 10) / 10; }
function setA(e, name, value) {
  const v = typeof value === "number" ? String(Math.round(value * 10) / 10) : String(value);
  const c = e._attrs || (e._attrs = {});
  if (c[name] !== v) { c[name] = v; e.setAttribute(name, v); }
}

// keyed element pool: reuse by key, remove the keys not seen this frame
function sync(pool, keys, make) {
  const seen = new Set();
  for (const k of keys) { seen.add(k); if (!pool.has(k)) pool.set(k, make(k)); }
  for (const [k, e] of pool) if (!seen.has(k)) { e.remove(); pool.delete(k); }
}

// ------------------------------------------------------------------ draw
function render() {
  state.dirty = false;
  const snap = state.snap;
  if (!snap) return;
  const r0 = performance.now();
  state.stats.frames += 1; state.stats.total += 1;
  const svg = $("map");
  const w = svg.clientWidth || 800, h = svg.clientHeight || 500;
  const view = fitView(snap, w, h);
  const X = (e) => (e - view.cx) * view.s + w / 2;
  const Y = (n) => h / 2 - (n - view.cy) * view.s;
  const lim = snap.limits, af = lim.alert_fraction;
  const pos = new Map(snap.vehicles.map((v) => [v.id, v.p_enu_m]));

  drawGrid(view, w, h, X, Y);

  // formation targets: ticks across each link where its ends would be at d_ij (centred)
  const targets = $("layer-targets");
  const des = snap.targets && snap.targets.desired_m;
  const dOf = (a, b) => typeof des === "number" ? des
    : Array.isArray(des) ? ((des.find((t) => t.a === a && t.b === b) || {}).d_m) : undefined;
  const tl = snap.links.filter((l) => dOf(l.a, l.b) !== undefined && dOf(l.a, l.b) !== null);
  sync(state.pools.targets, tl.map((l) => l.a + "-" + l.b),
       (k) => el("path", { class: "target", "data-target": k }, targets));
  for (const l of tl) {
    const pa = pos.get(l.a), pb = pos.get(l.b), d = dOf(l.a, l.b);
    const ax = X(pa[0]), ay = Y(pa[1]), bx = X(pb[0]), by = Y(pb[1]);
    // along the drawn (horizontal) projection, scaled by d_ij / d (d in 3-D): a link at its
    // target distance has its ticks on its ends whatever the height difference
    const len = Math.hypot(bx - ax, by - ay) || 1, half = len / 2 * d / (l.d_m || d);
    const ux = (bx - ax) / len, uy = (by - ay) / len, mx = (ax + bx) / 2, my = (ay + by) / 2;
    let p = "";
    for (const sgn of [-1, 1]) {
      const cx = mx + sgn * ux * half, cy = my + sgn * uy * half;
      p += `M${r1(cx - 6 * uy)},${r1(cy + 6 * ux)}L${r1(cx + 6 * uy)},${r1(cy - 6 * ux)}`;
    }
    const e = state.pools.targets.get(l.a + "-" + l.b);
    setA(e, "d", p);
    e.dataset.desired = d;
  }

  // routes (formation routes): polylines of ENU points
  const routes = (snap.targets && snap.targets.routes) || [];
  sync(state.pools.routes, routes.map((r, k) => String(r.id !== undefined ? r.id : k)),
       (k) => el("polyline", { class: "route", "data-route": k }, $("layer-routes")));
  routes.forEach((r, k) => {
    const e = state.pools.routes.get(String(r.id !== undefined ? r.id : k));
    setA(e, "points", (r.points_enu_m || []).map((p) => r1(X(p[0])) + "," + r1(Y(p[1]))).join(" "));
  });
  drawMission(snap.mission, X, Y);

  // links of the heard graph, coloured by their margin to Delta
  const links = $("layer-links");
  sync(state.pools.links, snap.links.map((l) => l.a + "-" + l.b),
       (k) => el("line", { "data-link": k }, links));
  for (const l of snap.links) {
    const e = state.pools.links.get(l.a + "-" + l.b);
    const pa = pos.get(l.a), pb = pos.get(l.b);
    setA(e, "x1", X(pa[0])); setA(e, "y1", Y(pa[1]));
    setA(e, "x2", X(pb[0])); setA(e, "y2", Y(pb[1]));
    setA(e, "stroke", marginColour(l.margin, af));
    setA(e, "stroke-width", l.initial ? 2.5 : 1.2);
    setA(e, "data-initial", l.initial ? "1" : "0");
    setA(e, "data-margin", String(l.margin));
  }

  // obstacles and their delta_o rings (around the surface)
  const obs = $("layer-obstacles");
  sync(state.pools.obstacles, snap.obstacles.map((o) => o.id), (k) => {
    const g = el("g", { class: "obstacle-g", "data-obstacle-id": k }, obs);
    el("circle", { class: "obstacle" }, g); el("circle", { class: "ring-obstacle" }, g);
    el("text", { dx: 4, dy: -4 }, g).textContent = k;
    return g;
  });
  const edge = 14;      // px: a far obstacle's marker sits this far inside the map's edge
  for (const o of snap.obstacles) {
    const g = state.pools.obstacles.get(o.id);
    if (o.p_enu_m[0] === null) continue;
    let x = X(o.p_enu_m[0]), y = Y(o.p_enu_m[1]);
    const far = x < 0 || x > w || y < 0 || y > h;
    if (far) {        // on the ray from the map's centre toward it, at the edge
      const dx = x - w / 2, dy = y - h / 2;
      const t = Math.min((w / 2 - edge) / Math.abs(dx || 1e-9), (h / 2 - edge) / Math.abs(dy || 1e-9));
      x = w / 2 + dx * t; y = h / 2 + dy * t;
    }
    setA(g, "transform", `translate(${r1(x)},${r1(y)})`);
    setA(g, "data-far", far ? "1" : "0");
    setA(g.children[0], "r", far ? 4 : Math.max((o.radius_m || 0) * view.s, 2));
    setA(g.children[1], "r", far ? 0 : ((o.radius_m || 0) + lim.delta_o_m) * view.s);
    let label = o.id;
    if (far) {        // how far it is from the nearest vehicle (its surface)
      let best = Infinity;
      for (const v of snap.vehicles) if (v.p_enu_m[0] !== null)
        best = Math.min(best, Math.hypot(v.p_enu_m[0] - o.p_enu_m[0], v.p_enu_m[1] - o.p_enu_m[1]));
      if (isFinite(best)) label += ` ${Math.round(Math.max(best - (o.radius_m || 0), 0))} m`;
    }
    const txt = g.children[2];
    if (txt.textContent !== label) txt.textContent = label;
    setA(txt, "text-anchor", far && x > w / 2 ? "end" : "start");
    setA(txt, "dx", far && x > w / 2 ? -6 : 4);
  }

  // vehicles: body, delta ring, heading, velocity over 1 s, id label
  const vl = $("layer-vehicles");
  sync(state.pools.vehicles, snap.vehicles.map((v) => String(v.id)), (k) => {
    const g = el("g", { class: "vehicle", "data-vehicle-id": k }, vl);
    el("circle", { class: "ring-delta" }, g);
    el("line", { class: "velocity" }, g);
    el("line", { class: "heading" }, g);
    el("circle", { class: "body", r: 5 }, g);
    el("text", { dx: 7, dy: -7 }, g).textContent = k;
    return g;
  });
  for (const v of snap.vehicles) {
    const g = state.pools.vehicles.get(String(v.id));
    const [e, n] = v.p_enu_m;
    if (e === null || n === null) continue;
    setA(g, "transform", `translate(${r1(X(e))},${r1(Y(n))})`);
    setA(g, "data-ok", v.ok ? "true" : "false");
    const [ring, vel, head] = g.children;
    setA(ring, "r", lim.delta_m * view.s);
    const ve = v.v_enu_mps[0] || 0, vn = v.v_enu_mps[1] || 0;
    setA(vel, "x2", ve * view.s); setA(vel, "y2", -vn * view.s);
    if (v.yaw_enu_rad !== null && v.yaw_enu_rad !== undefined) {
      setA(head, "x2", 14 * Math.cos(v.yaw_enu_rad)); setA(head, "y2", -14 * Math.sin(v.yaw_enu_rad));
    } else { setA(head, "x2", 0); setA(head, "y2", 0); }
  }

  // scale bar: a round length near a fifth of the width
  const len = niceLength(w / 5 / view.s);
  const sb = $("scale-bar");
  setA(sb.children[0], "x1", 12); setA(sb.children[0], "x2", 12 + len * view.s);
  setA(sb.children[0], "y1", h - 14); setA(sb.children[0], "y2", h - 14);
  setA(sb.children[1], "x", 12); setA(sb.children[1], "y", h - 20);
  sb.children[1].textContent = len + " m";
  sb.dataset.metres = len;
  const north = $("north").children[0]; setA(north, "x", w - 90); setA(north, "y", 16);

  drawPanel(snap);
  drawPlots(snap);
  drawTable(snap);
  drawReplay(snap);
  const ms = performance.now() - r0;
  state.stats.renderMsSum += ms; state.stats.renderMsMax = Math.max(state.stats.renderMsMax, ms);
  updateStats();
}

// the virtual leader r(t) now (ring), the formation's centroid (dot) and the tracking error
// between them (a line); hidden without a mission
function drawMission(m, X, Y) {
  const layer = $("layer-routes");
  let g = $("mission-marks");
  if (!g) {
    g = el("g", { id: "mission-marks" }, layer);
    el("line", { id: "tracking-line", class: "tracking" }, g);
    el("circle", { id: "reference-marker", class: "reference", r: 7 }, g);
    el("circle", { id: "centroid-marker", class: "centroid", r: 3.5 }, g);
  }
  const ref = m && m.reference_enu_m, cen = m && m.centroid_enu_m;
  setA(g, "visibility", ref && ref[0] !== null ? "visible" : "hidden");
  if (!ref || ref[0] === null) return;
  const rm = $("reference-marker"), cm = $("centroid-marker"), tl = $("tracking-line");
  setA(rm, "cx", X(ref[0])); setA(rm, "cy", Y(ref[1]));
  rm.dataset.e = ref[0]; rm.dataset.n = ref[1];
  const c = cen && cen[0] !== null ? cen : ref;
  setA(cm, "cx", X(c[0])); setA(cm, "cy", Y(c[1]));
  cm.dataset.e = c[0]; cm.dataset.n = c[1];
  setA(tl, "x1", X(ref[0])); setA(tl, "y1", Y(ref[1])); setA(tl, "x2", X(c[0])); setA(tl, "y2", Y(c[1]));
}

function drawGrid(view, w, h, X, Y) {
  const g = $("layer-grid");
  const step = niceLength(w / 8 / view.s);
  const e0 = view.cx - w / 2 / view.s, e1 = view.cx + w / 2 / view.s;
  const n0 = view.cy - h / 2 / view.s, n1 = view.cy + h / 2 / view.s;
  let d = "";
  for (let e = Math.ceil(e0 / step) * step; e <= e1; e += step) d += `M${r1(X(e))},0V${h}`;
  for (let n = Math.ceil(n0 / step) * step; n <= n1; n += step) d += `M0,${r1(Y(n))}H${w}`;
  if (!g.firstChild) el("path", { class: "grid" }, g);
  setA(g.firstChild, "d", d);
}

function drawPanel(snap) {
  const h = snap.health, lim = snap.limits, af = lim.alert_fraction;
  $("swarm-name").textContent = snap.swarm || "";
  $("source").textContent = snap.source || "";
  const t = $("snapshot-t"); t.textContent = fmt(snap.t_s, 1); t.dataset.value = snap.t_s; t.dataset.seq = snap.seq;
  const lam = $("lambda2");
  lam.textContent = h.lambda2 === null ? "–" : h.lambda2.toFixed(3);
  lam.dataset.value = h.lambda2 === null ? "" : h.lambda2;
  lam.dataset.alarm = h.lambda2 !== null && h.lambda2 <= 1e-9 && h.vehicles_total > 1 ? "1" : "0";
  const put = (id, x, what) => {
    const e = $(id);
    e.textContent = x.m === null ? "–" : `${fmt(x.m)} m ${what} (${pct(x.margin)})`;
    e.dataset.value = x.m === null ? "" : x.m;
    e.dataset.margin = x.margin === null ? "" : x.margin;
    e.dataset.alarm = x.margin !== null && x.margin < af ? "1" : "0";
  };
  put("min-pair", h.min_pair, h.min_pair.pair ? h.min_pair.pair.join("-") : "");
  put("min-obstacle", h.min_obstacle, h.min_obstacle.pair ? h.min_obstacle.pair.join("/") : "");
  put("max-link", h.max_link, h.max_link.pair ? h.max_link.pair.join("-") : "");
  // the airspace rows show only where the swarm has a floor or a ceiling
  $("floor-row").hidden = !h.floor || h.floor.margin === null;
  if (!$("floor-row").hidden) put("floor", h.floor, h.floor.pair ? `vehicle ${h.floor.pair[0]}` : "");
  $("ceiling-row").hidden = !h.ceiling || h.ceiling.margin === null;
  if (!$("ceiling-row").hidden) put("ceiling", h.ceiling, h.ceiling.pair
    ? `vehicle ${h.ceiling.pair[0]} of ${fmt(h.ceiling.limit_m, 0)} m ${h.ceiling.source}` : "");
  $("vehicles-ok").textContent = `${h.vehicles_ok} / ${h.vehicles_total}`;
  const m = snap.mission, me = $("mission");
  $("mission-row").hidden = !m;
  if (m) {
    const len = m.loop ? "loop" : `${fmt(m.length_m, 0)} m`;
    me.textContent = `${fmt(m.progress_m, 0)} / ${len}, error ${fmt(m.tracking_error_m)} m`
      + (m.altitude_error_max_m === null ? "" : `, |z − r_z| ≤ ${fmt(m.altitude_error_max_m)} m`);
    me.dataset.progress = m.progress_m; me.dataset.length = m.length_m;
    me.dataset.value = m.tracking_error_m === null ? "" : m.tracking_error_m;
  }
  const ul = $("alerts");
  const keys = snap.alerts.map((a) => a.key + "|" + a.text).join("\n");
  if (ul.dataset.keys !== keys) {
    ul.dataset.keys = keys;
    ul.replaceChildren(...snap.alerts.map((a) => {
      const li = document.createElement("li"); li.dataset.alertKey = a.key; li.textContent = a.text; return li;
    }));
  }
  $("alert-count").textContent = snap.alerts.length;
  const evs = snap.events;
  $("events-box").hidden = !Array.isArray(evs) || !evs.length;
  if (Array.isArray(evs)) {
    const ek = evs.map((e) => e.t_s + e.text).join("\n"), eu = $("events");
    if (eu.dataset.keys !== ek) {
      eu.dataset.keys = ek;
      eu.replaceChildren(...evs.slice().reverse().map((e) => {   // newest first
        const li = document.createElement("li"); li.dataset.kind = e.kind;
        li.textContent = `${fmt(e.t_s, 1)} s ${e.kind}: ${e.text}`; return li;
      }));
    }
  }
}

function drawPlots(snap) {
  const hist = state.history, af = snap.limits.alert_fraction;
  const cursor = state.fullHistory ? snap.t_s : null;
  const n = hist.t_s.length, key = `${n}|${n ? hist.t_s[n - 1] : ""}|${cursor}|${af}`;
  if (key === state.plotKey) return;       // nothing new to plot (a paused replay, a still swarm)
  state.plotKey = key;
  plot("plot-lambda2", hist.t_s, hist.lambda2, [0], cursor);
  plot("plot-pair", hist.t_s, hist.pair, [0, af], cursor);
  plot("plot-obstacle", hist.t_s, hist.obstacle, [0, af], cursor);
  plot("plot-link", hist.t_s, hist.link, [0, af], cursor);
}

function plot(id, t, y, refs, cursor) {
  const c = $(id), ctx = c.getContext("2d");
  const W = c.width, H = c.height;
  ctx.clearRect(0, 0, W, H);
  const pts = [];
  for (let k = 0; k < t.length; k++) if (y[k] !== null && y[k] !== undefined) pts.push([t[k], y[k]]);
  c.dataset.points = pts.length;
  if (!pts.length) return;
  let t0 = pts[0][0], t1 = pts[pts.length - 1][0];
  if (t1 <= t0) t1 = t0 + 1;
  let y0 = Math.min(...refs), y1 = Math.max(...refs);
  for (const p of pts) { if (p[1] < y0) y0 = p[1]; if (p[1] > y1) y1 = p[1]; }
  if (y1 - y0 < 1e-9) y1 = y0 + 1;
  const px = (x) => 30 + (x - t0) / (t1 - t0) * (W - 34), py = (v) => H - 4 - (v - y0) / (y1 - y0) * (H - 10);
  ctx.font = "9px sans-serif"; ctx.fillStyle = "#6b6f73";
  ctx.fillText(y1.toPrecision(3), 1, 10); ctx.fillText(y0.toPrecision(3), 1, H - 3);
  ctx.strokeStyle = "#d62f2f"; ctx.setLineDash([3, 3]); ctx.lineWidth = 1;
  for (const r of refs) { ctx.beginPath(); ctx.moveTo(30, py(r)); ctx.lineTo(W, py(r)); ctx.stroke(); }
  ctx.setLineDash([]); ctx.strokeStyle = "#1a73e8"; ctx.lineWidth = 1.5; ctx.beginPath();
  pts.forEach((p, k) => (k ? ctx.lineTo(px(p[0]), py(p[1])) : ctx.moveTo(px(p[0]), py(p[1]))));
  ctx.stroke();
  if (cursor !== null && cursor !== undefined) {
    ctx.strokeStyle = "#20252b"; ctx.beginPath(); ctx.moveTo(px(cursor), 0); ctx.lineTo(px(cursor), H); ctx.stroke();
  }
}

function drawTable(snap) {
  const body = $("vehicle-table").tBodies[0];
  sync(state.pools.rows, snap.vehicles.map((v) => String(v.id)), (k) => {
    const tr = document.createElement("tr"); tr.dataset.rowVehicleId = k;
    for (let c = 0; c < 8; c++) tr.appendChild(document.createElement("td"));
    body.appendChild(tr);
    return tr;
  });
  for (const v of snap.vehicles) {
    const tr = state.pools.rows.get(String(v.id));
    tr.dataset.ok = v.ok ? "true" : "false";
    const speed = v.v_enu_mps[0] === null ? null : Math.hypot(...v.v_enu_mps.map((x) => x || 0));
    const ages = Object.entries(v.link_ages_s || {}).map(([k, a]) => `${k}:${fmt(a, 2)}`).join(" ");
    const heard = v.heard === null ? "?" : (ages || v.heard.join(" ") || "none");
    const cells = [v.id, v.phase || "–", v.mode || "–", v.armed === null ? "–" : (v.armed ? "yes" : "no"),
                   fmt(v.height_above_home_m, 1), fmt(speed, 2),
                   v.hover_estimate === null ? "–" : fmt(v.hover_estimate, 3), heard];
    cells.forEach((x, c) => { const td = tr.children[c]; const s = String(x); if (td.textContent !== s) td.textContent = s; });
  }
}

function drawReplay(snap) {
  const box = $("replay");
  if (!snap.replay) { box.hidden = true; return; }
  box.hidden = false;
  const r = snap.replay, sl = $("replay-slider");
  sl.max = r.t_end_s; sl.min = r.t_start_s || 0;
  if (!state.dragging) sl.value = snap.t_s;
  $("replay-t").textContent = `${fmt(snap.t_s, 1)} / ${fmt(r.t_end_s, 1)} s`;
  $("replay-play").textContent = r.playing ? "pause" : "play";
  $("replay-play").dataset.playing = r.playing ? "1" : "0";
}

function control(body) {
  fetch("api/control", { method: "POST", headers: { "Content-Type": "application/json" },
                         body: JSON.stringify(body) }).catch(() => {});
}

function updateStats() {
  const s = state.stats, now = performance.now(), dt = (now - s.t0) / 1000;
  if (dt >= 2) {
    s.snapRate = s.snapshots / dt; s.fps = s.frames / dt;
    s.renderMs = s.frames ? s.renderMsSum / s.frames : 0;
    s.snapshots = 0; s.frames = 0; s.t0 = now; s.renderMsSum = 0;
    $("stats").textContent = `${s.snapRate.toFixed(1)} snapshots/s, ${s.fps.toFixed(1)} frames/s`;
  }
}

window.addEventListener("DOMContentLoaded", () => {
  const sl = $("replay-slider");
  sl.addEventListener("pointerdown", () => { state.dragging = true; });
  sl.addEventListener("pointerup", () => { state.dragging = false; });
  sl.addEventListener("input", () => control({ seek_s: Number(sl.value) }));
  $("replay-play").addEventListener("click", () => control({ playing: $("replay-play").dataset.playing !== "1" }));
  $("replay-speed").addEventListener("change", (e) => control({ speed: Number(e.target.value) }));
  window.addEventListener("resize", () => { state.view = null; if (state.snap) requestAnimationFrame(render); });
  connect();
});

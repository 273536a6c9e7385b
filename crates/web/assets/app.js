// gearwatch live view: the overview (#/) and a machine page (#/m/SITE/HOST/MACHINE),
// both fed by Server-Sent Events from /api/events; charts drawn on canvas. No external
// scripts. `window.gw` exposes what the page shows to the browser test (when each
// machine's state was last seen to change, the trend points drawn).
"use strict";

const gw = (window.gw = { machines: new Map(), seen: {}, trendPoints: 0, page: "", errors: [], events: 0, drops: 0 });
window.addEventListener("error", (e) => gw.errors.push(String(e.message)));
window.addEventListener("unhandledrejection", (e) => gw.errors.push(String(e.reason)));
const $ = (sel) => document.querySelector(sel);
const esc = (s) => String(s ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
const fmt = (x, d = 2) => (x === null || x === undefined || Number.isNaN(x) ? "–" : Number(x).toFixed(d));
const STATES = ["DANGER", "ALERT", "NOT_OK", "OK"];
const COLORS = { OK: "#1b7f3b", ALERT: "#c77700", DANGER: "#b3141b", NOT_OK: "#5b6270" };

function ago(iso) {
  const t = iso ? Date.parse(iso) : NaN;
  // Before 2001: a status with no real time (a detector that has not started judging).
  if (!(t > 978307200000)) return "";
  const s = Math.max(0, (Date.now() - t) / 1000);
  if (s < 90) return `${s.toFixed(0)} s ago`;
  if (s < 5400) return `${(s / 60).toFixed(0)} min ago`;
  if (s < 172800) return `${(s / 3600).toFixed(1)} h ago`;
  return `${(s / 86400).toFixed(1)} days ago`;
}

function depthText(m) {
  if (m.estimated_depth_mm === null || m.estimated_depth_mm === undefined) return "–";
  const r = m.depth_range_mm ? ` (${fmt(m.depth_range_mm[0])}–${fmt(m.depth_range_mm[1])})` : "";
  return `${fmt(m.estimated_depth_mm)} mm${r}`;
}

// ---- the event stream ----------------------------------------------------------
let source = null;
function connect(machine, handlers) {
  if (source) source.close();
  const url = "/api/events" + (machine ? `?machine=${encodeURIComponent(machine)}` : "");
  source = new EventSource(url);
  source.onopen = () => { $("#conn").textContent = "live"; $("#conn").className = "conn live"; };
  source.onerror = () => { gw.drops++; $("#conn").textContent = "reconnecting…"; $("#conn").className = "conn"; };
  source.addEventListener("snapshot", (e) => {
    gw.machines.clear();
    for (const m of JSON.parse(e.data)) { gw.machines.set(m.id, m); note(m); }
    handlers.snapshot && handlers.snapshot();
  });
  source.addEventListener("machine", (e) => {
    const m = JSON.parse(e.data);
    gw.events++;
    gw.machines.set(m.id, m);
    note(m);
    handlers.machine && handlers.machine(m);
  });
  for (const kind of ["trend", "alarm"]) {
    source.addEventListener(kind, (e) => handlers[kind] && handlers[kind](JSON.parse(e.data)));
  }
}

// When the page first showed each machine in each state (ms since the epoch).
function note(m) {
  const s = (gw.seen[m.id] ||= {});
  if (s.state !== m.state) { s.state = m.state; s[m.state] = Date.now(); }
}

function summary() {
  const n = { OK: 0, ALERT: 0, DANGER: 0, NOT_OK: 0 };
  let down = 0;
  for (const m of gw.machines.values()) { n[m.state]++; if (!m.reachable) down++; }
  $("#summary").innerHTML = `<span class="counts">${STATES.map((s) => `<span><span class="state ${s}">${s}</span> ${n[s]}</span>`).join("")}${down ? `<span class="unreachable">${down} unreachable</span>` : ""}</span>`;
}

// ---- the overview --------------------------------------------------------------
function overview() {
  gw.page = "overview";
  $("#main").innerHTML = `<div class="toolbar"><input type="search" id="filter" placeholder="filter machines" aria-label="filter machines">
    <span class="muted" id="shown"></span></div>
    <table><thead><tr><th>machine</th><th>state</th><th class="hide-narrow">since</th><th>depth (range)</th><th class="hide-narrow">last alarm</th><th class="hide-narrow">reason</th></tr></thead>
    <tbody id="rows"></tbody></table>`;
  const rows = new Map();
  const tbody = $("#rows");
  let filter = "";
  const order = (a, b) => STATES.indexOf(a.state) - STATES.indexOf(b.state) || a.id.localeCompare(b.id);
  const cells = (m) => `<td><b>${esc(m.machine)}</b><br><span class="muted">${esc(m.site)}/${esc(m.host)}</span>${m.reachable ? "" : ' <span class="unreachable">unreachable</span>'}</td>
    <td><span class="state ${esc(m.state)}">${esc(m.state)}</span></td>
    <td class="hide-narrow muted" data-since="${esc(m.since || "")}">${esc(ago(m.since))}</td>
    <td class="num">${esc(depthText(m))}</td>
    <td class="hide-narrow">${m.last_alarm ? `<span class="state ${esc(m.last_alarm.state)}">${esc(m.last_alarm.state)}</span> <span class="muted">${esc(ago(m.last_alarm.time))}</span>` : "–"}</td>
    <td class="hide-narrow muted">${esc(m.reason)}</td>`;
  const visible = (m) => !filter || m.id.toLowerCase().includes(filter);
  function row(m) {
    let tr = rows.get(m.id);
    if (!tr) {
      tr = document.createElement("tr");
      tr.className = "machine";
      tr.dataset.id = m.id;
      tr.onclick = () => (location.hash = `#/m/${m.id}`);
      rows.set(m.id, tr);
    }
    tr.innerHTML = cells(m);
    tr.dataset.state = m.state;
    tr.hidden = !visible(m);
    return tr;
  }
  function all() {
    const frag = document.createDocumentFragment();
    rows.clear();
    [...gw.machines.values()].sort(order).forEach((m) => frag.appendChild(row(m)));
    tbody.replaceChildren(frag);
    shown();
    summary();
    // When the first full list was in the page (ms since navigation: the browser test).
    if (!gw.firstRender && gw.machines.size) gw.firstRender = { ms: performance.now(), machines: gw.machines.size };
  }
  function shown() {
    let n = 0;
    for (const tr of rows.values()) n += !tr.hidden;
    $("#shown").textContent = `${n} of ${rows.size} machines`;
  }
  $("#filter").oninput = (e) => {
    filter = e.target.value.trim().toLowerCase();
    for (const [id, tr] of rows) tr.hidden = !visible(gw.machines.get(id));
    shown();
  };
  // Worse states first: a machine whose state changed moves to its place.
  let resort = null;
  connect(null, {
    snapshot: all,
    machine: (m) => {
      const had = rows.has(m.id);
      const before = had && rows.get(m.id).dataset.state;
      const tr = row(m);
      if (!had || before !== m.state) { resort ||= setTimeout(() => { resort = null; if (gw.page === "overview") all(); }, 200); }
      else tr.hidden = !visible(m);
      summary();
    },
  });
  // The "since" column ages without events.
  clearInterval(gw.ticker);
  gw.ticker = setInterval(() => {
    for (const td of tbody.querySelectorAll("td[data-since]")) td.textContent = ago(td.dataset.since);
  }, 5000);
}

// ---- charts --------------------------------------------------------------------
function niceStep(span, n) {
  const raw = span / Math.max(1, n);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 5, 10].map((k) => k * p).find((s) => s >= raw) || p;
}

// Draws `series` of `points` on a canvas: state band behind, optional horizontal
// lines (setpoints), an optional range band (lo/hi keys).
function chart(canvas, points, opt) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  canvas.width = w * dpr; canvas.height = h * dpr;
  const g = canvas.getContext("2d");
  g.scale(dpr, dpr);
  g.clearRect(0, 0, w, h);
  const L = 48, R = 8, T = 8, B = 22;
  const t0 = opt.t0, t1 = opt.t1;
  let lo = Infinity, hi = -Infinity;
  const vals = (p) => [...opt.series.map((s) => p[s.key]), ...(opt.band ? [p[opt.band[0]], p[opt.band[1]]] : [])];
  for (const p of points) for (const v of vals(p)) if (v !== null && Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  for (const l of opt.lines || []) { lo = Math.min(lo, l.y); hi = Math.max(hi, l.y * 1.15); }
  if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
  if (opt.zero) lo = Math.min(lo, 0);
  if (hi - lo < 1e-9) { hi = lo + 1; }
  const X = (t) => L + ((t - t0) / Math.max(1, t1 - t0)) * (w - L - R);
  const Y = (v) => T + (1 - (v - lo) / (hi - lo)) * (h - T - B);
  // State band.
  for (let i = 0; i < points.length; i++) {
    const p = points[i], q = points[i + 1];
    const xa = X(p.t_ms), xb = q ? X(q.t_ms) : X(p.t_ms + opt.width_ms);
    g.fillStyle = COLORS[p.state] + "22";
    g.fillRect(xa, T, Math.max(1, xb - xa), h - T - B);
  }
  // Grid and axes.
  g.strokeStyle = "#e3e6eb"; g.fillStyle = "#4a5160"; g.font = "11px system-ui, sans-serif"; g.lineWidth = 1;
  const ys = niceStep(hi - lo, 4);
  for (let v = Math.ceil(lo / ys) * ys; v <= hi; v += ys) {
    g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(w - R, Y(v)); g.stroke();
    g.fillText(Math.abs(v) >= 100 ? v.toFixed(0) : +v.toPrecision(3), 4, Y(v) + 4);
  }
  const span = t1 - t0;
  const ts = [1e3, 5e3, 1e4, 3e4, 6e4, 3e5, 6e5, 18e5, 36e5, 108e5, 216e5, 864e5].find((s) => span / s <= 6) || 864e5;
  for (let t = Math.ceil(t0 / ts) * ts; t <= t1; t += ts) {
    const d = new Date(t);
    const label = span > 2 * 864e5 ? `${d.getMonth() + 1}/${d.getDate()} ${String(d.getHours()).padStart(2, "0")}h`
      : d.toTimeString().slice(0, span > 6e5 ? 5 : 8);
    g.fillText(label, X(t) - 18, h - 6);
  }
  // Range band.
  if (opt.band) {
    g.fillStyle = "rgba(60,90,160,0.18)";
    g.beginPath();
    let started = false;
    const up = points.filter((p) => Number.isFinite(p[opt.band[0]]) && Number.isFinite(p[opt.band[1]]));
    for (const p of up) { const x = X(p.t_ms), y = Y(p[opt.band[1]]); started ? g.lineTo(x, y) : g.moveTo(x, y); started = true; }
    for (const p of up.slice().reverse()) g.lineTo(X(p.t_ms), Y(p[opt.band[0]]));
    if (started) g.fill();
  }
  // Setpoints.
  for (const l of opt.lines || []) {
    g.strokeStyle = l.color; g.setLineDash([6, 4]);
    g.beginPath(); g.moveTo(L, Y(l.y)); g.lineTo(w - R, Y(l.y)); g.stroke(); g.setLineDash([]);
    g.fillStyle = l.color; g.fillText(l.label, w - R - g.measureText(l.label).width - 2, Y(l.y) - 3);
  }
  // Series; a gap of more than three buckets breaks the line.
  for (const s of opt.series) {
    g.strokeStyle = s.color; g.lineWidth = 1.5; g.beginPath();
    let prev = null;
    for (const p of points) {
      const v = p[s.key];
      if (v === null || !Number.isFinite(v)) { prev = null; continue; }
      const x = X(p.t_ms), y = Y(v);
      if (prev !== null && p.t_ms - prev <= 3 * opt.width_ms) g.lineTo(x, y); else g.moveTo(x, y);
      prev = p.t_ms;
    }
    g.stroke();
  }
}

// ---- a machine page ------------------------------------------------------------
const WINDOWS = [["10 min", 6e5], ["1 h", 36e5], ["1 day", 864e5], ["3 days", 2592e5]];
const CHARTS = [
  { id: "decision", title: "Decision over its ALERT threshold", series: [{ key: "sequential", color: "#1d2330", label: "decision / threshold" }], lines: [{ y: 1, color: "#c77700", label: "ALERT" }], zero: true },
  { id: "matched", title: "Matched filter and window power (σ from the baseline)", series: [{ key: "z_matched_fast", color: "#2b6cb0", label: "matched, fast" }, { key: "z_matched_slow", color: "#805ad5", label: "matched, slow" }, { key: "z_fast", color: "#38a169", label: "power, fast" }, { key: "z_slow", color: "#d69e2e", label: "power, slow" }] },
  { id: "residual", title: "Residual RMS (m/s²) and kurtosis", series: [{ key: "residual_rms", color: "#2b6cb0", label: "RMS" }, { key: "residual_kurtosis", color: "#c53030", label: "kurtosis" }] },
  { id: "depth", title: "Estimated crack depth (mm) and its range", series: [{ key: "depth_mm", color: "#b3141b", label: "estimate" }], band: ["depth_low_mm", "depth_high_mm"], zero: true },
];

async function machinePage(id) {
  gw.page = "machine";
  gw.trendPoints = 0;
  let windowMs = WINDOWS[0][1];
  $("#main").innerHTML = `<h2 id="title">${esc(id)}</h2><div id="head" class="muted"></div>
    <div class="toolbar">${WINDOWS.map(([l, ms]) => `<button data-ms="${ms}">${l}</button>`).join("")}
    <button id="ack" disabled title="acknowledge the latched alarms">acknowledge</button><span id="ackmsg" class="muted"></span></div>
    <div class="cards">${CHARTS.map((c) => `<div class="card"><h3>${esc(c.title)}</h3><canvas class="chart" id="c-${c.id}"></canvas>
      <div class="legend">${c.series.map((s) => `<span><i style="background:${s.color}"></i>${esc(s.label)}</span>`).join("")}${c.band ? '<span><i style="background:rgba(60,90,160,.35)"></i>range</span>' : ""}</div></div>`).join("")}</div>
    <h3>Alarms</h3><table class="alarms"><thead><tr><th>time</th><th>event</th><th>state</th><th>reason</th></tr></thead><tbody id="alarms"></tbody></table>`;
  let points = [];
  const width = () => (windowMs > 36e5 ? 6e4 : 1e3);
  const head = () => {
    const m = gw.machines.get(id);
    if (!m) { $("#head").textContent = "not known to this server"; return; }
    $("#head").innerHTML = `<span class="state ${esc(m.state)}">${esc(m.state)}</span> since ${esc(ago(m.since))} · ${esc(m.reason)} · depth ${esc(depthText(m))} · ${m.reachable ? "reachable" : '<span class="unreachable">unreachable</span>'}${m.speed_rpm ? ` · ${fmt(m.speed_rpm, 0)} rpm` : ""}`;
    summary();
  };
  // Redraws coalesced to at most ten a second (a timer, not animation frames: those
  // stop in a hidden tab, and the page's state should not depend on being looked at).
  let pending = false;
  const draw = () => {
    if (pending) return;
    pending = true;
    setTimeout(() => {
      pending = false;
      // The window, or from the first point when the run is younger (the chart grows
      // as it runs), at least a minute.
      const t1 = Date.now();
      const first = points.length ? points[0].t_ms : t1;
      const t0 = Math.max(t1 - windowMs, Math.min(first, t1 - 60e3));
      const shown = points.filter((p) => p.t_ms >= t0);
      for (const c of CHARTS) chart(document.getElementById(`c-${c.id}`), shown, { ...c, t0, t1, width_ms: width() });
      gw.trendPoints = shown.length;
    }, 100);
  };
  const alarmRow = (a) => `<tr><td class="num">${esc(a.time)}</td><td>${esc(a.event)}</td><td><span class="state ${esc(a.state)}">${esc(a.state)}</span></td><td>${esc(a.reason)}</td></tr>`;
  async function load() {
    const since = Date.now() - windowMs;
    const r = await fetch(`/api/machines/${id}/trend?since=${since}`);
    points = r.ok ? await r.json() : [];
    const a = await fetch(`/api/machines/${id}/alarms`);
    const list = a.ok ? await a.json() : [];
    $("#alarms").innerHTML = list.slice().reverse().map(alarmRow).join("") || '<tr><td colspan="4" class="muted">none</td></tr>';
    for (const b of document.querySelectorAll("button[data-ms]")) b.classList.toggle("on", +b.dataset.ms === windowMs);
    draw();
  }
  for (const b of document.querySelectorAll("button[data-ms]")) b.onclick = () => { windowMs = +b.dataset.ms; load(); };
  const info = await (await fetch("/api/info")).json().catch(() => ({}));
  const ack = $("#ack");
  ack.disabled = !info.acknowledge;
  if (!info.acknowledge) ack.title = "acknowledging needs gearwatch-web --allow-ack, from this host";
  ack.onclick = async () => {
    const r = await fetch(`/api/machines/${id}/ack`, { method: "POST" });
    const v = await r.json().catch(() => ({}));
    $("#ackmsg").textContent = r.ok ? "acknowledged" : v.error || `failed (${r.status})`;
  };
  connect(id, {
    snapshot: head,
    machine: (m) => m.id === id && head(),
    trend: (e) => {
      if (e.id !== id) return;
      const p = e.point;
      if (windowMs > 36e5) return; // coarse windows refresh from the API
      const last = points[points.length - 1];
      if (last && last.t_ms === p.t_ms) points[points.length - 1] = p; else points.push(p);
      draw();
    },
    alarm: (e) => {
      if (e.id !== id) return;
      const tb = $("#alarms");
      if (tb.querySelector("td[colspan]")) tb.innerHTML = "";
      tb.insertAdjacentHTML("afterbegin", alarmRow(e.alarm));
    },
  });
  await load();
  clearInterval(gw.ticker);
  gw.ticker = setInterval(() => { head(); windowMs > 36e5 ? load() : draw(); }, windowMs > 36e5 ? 60000 : 5000);
}

// ---- routing -------------------------------------------------------------------
function route() {
  const h = location.hash || "#/";
  if (h.startsWith("#/m/")) machinePage(decodeURIComponent(h.slice(4)));
  else overview();
}
window.addEventListener("hashchange", route);
window.addEventListener("resize", () => gw.page === "machine" && route());
route();

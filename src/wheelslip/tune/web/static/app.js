// wheelslip tune: the comparison page. Talks to the JSON API of wheelslip.tune.web.server.
"use strict";

const TOKEN = document.querySelector('meta[name="wheelslip-token"]').content;
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
let current = null;   // last state with status "ready"
let busy = false;     // an answer is being sent or the next pair computed
let pollTimer = null;

function $(id) { return document.getElementById(id); }

function fmt(v, digits) {
  if (v === null || v === undefined) return "-";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(2);
  return v.toFixed(digits === undefined ? 3 : digits);
}

function paramText(p) {
  return Object.entries(p).map(([k, v]) => `${k}=${Number.isInteger(v) ? v : Number(v.toPrecision(4))}`).join("  ");
}

// ---------------------------------------------------------------- plots
// One scale for A and B (round ticks), time in s, overlay of A on B, difference B - A, zoom
// (drag over a plot; double-click or "reset zoom" to undo) and hover (values at the cursor).
const view = { mode: "side", zoom: null, hoverT: null };
const WIDE = 3.4, THIN = 1.2;
const PANELS = [
  { id: "slip", ylabel: "slip (%)", unit: "%", clip: [-40, 40], series: [
    { key: "kappa_RL", label: "slip RL", color: "#2ca02c", width: WIDE, alpha: 0.45, scale: 100 },
    { key: "kappa_RR", label: "slip RR", color: "#d62728", width: THIN, dash: [5, 3], scale: 100 },
    { key: "kappa_ref", label: "reference", color: "#000", width: 1, dash: [2, 2], scale: 100 },
  ] },
  { id: "torque", ylabel: "motor torque (N m)", unit: "N m", series: [
    { key: "motor_torque", label: "motor", color: "#1f77b4", width: WIDE, alpha: 0.45 },
    { key: "motor_torque_cmd", label: "command", color: "#d62728", width: THIN, dash: [5, 3] },
    { key: "torque_request", label: "driver", color: "#888", width: 1, dash: [2, 2] },
  ] },
  { id: "mu", ylabel: "friction (-)", unit: "", series: [
    { key: "mu_RL", label: "mu RL", color: "#2ca02c", width: WIDE, alpha: 0.45 },
    { key: "mu_RR", label: "mu RR", color: "#d62728", width: THIN, dash: [5, 3] },
  ] },
];

// Round tick positions covering [lo, hi]: steps of 1, 2, 2.5 or 5 times a power of ten.
function niceTicks(lo, hi, n) {
  n = n || 5;
  if (!(hi > lo)) { hi = lo + 1; lo = lo - 1; }
  const raw = (hi - lo) / n, p = Math.pow(10, Math.floor(Math.log10(raw)));
  let step = 10 * p;
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= raw) { step = m * p; break; }
  const t0 = Math.floor(lo / step + 1e-9) * step, t1 = Math.ceil(hi / step - 1e-9) * step;
  const ticks = [];
  for (let v = t0; v <= t1 + step * 1e-6; v += step) ticks.push(Math.abs(v) < step * 1e-9 ? 0 : +v.toPrecision(12));
  return { lo: t0, hi: t1, step: step, ticks: ticks };
}

function tickText(v, step) {
  let d = 0;  // as many decimals as the step needs (2.5 -> 1, 0.2 -> 1, 0.05 -> 2)
  while (d < 6 && Math.abs(Math.round(step * Math.pow(10, d)) - step * Math.pow(10, d)) > 1e-6) d++;
  return v.toFixed(d);
}

function values(tr, s) {
  const a = tr[s.key] || [], k = s.scale || 1;
  return a.map((v) => (v === null || v === undefined ? null : v * k));
}

// The candidates shown: a and b, and c in a three-run question.
function shown() { return current && current.c ? ["a", "b", "c"] : ["a", "b"]; }

// The series a panel of candidate `which` shows in the current view mode.
function panelSeries(panel, which, m = 0) {
  const A = runOf(current.a, m).traces || {}, own = runOf(current[which], m).traces || {};
  const tag = which.toUpperCase();
  if (which !== "a" && view.mode === "diff") {
    return panel.series.map((s) => {
      const yb = values(own, s), ya = values(A, s);
      return { ...s, label: `${s.label}: ${tag} - A`, y: yb.map((v, i) => (v === null || ya[i] === null || ya[i] === undefined ? null : v - ya[i])) };
    });
  }
  const out = panel.series.map((s) => ({ ...s, y: values(own, s) }));
  if (which !== "a" && view.mode === "overlay") {
    for (const s of panel.series) if (s.key !== "kappa_ref" && s.key !== "torque_request")
      out.unshift({ ...s, label: `A ${s.label}`, color: "#7f7f7f", width: 1, alpha: 1, dash: [1, 2], y: values(A, s) });
  }
  return out;
}

function xRange(t) {
  const x0 = t[0], x1 = t[t.length - 1];
  return view.zoom ? [Math.max(x0, view.zoom[0]), Math.min(x1, view.zoom[1])] : [x0, x1];
}

function yRange(t, seriesLists, clip) {
  const [x0, x1] = xRange(t);
  let lo = Infinity, hi = -Infinity;
  for (const list of seriesLists) for (const s of list) s.y.forEach((v, i) => {
    if (v !== null && isFinite(v) && t[i] >= x0 && t[i] <= x1) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  });
  if (!isFinite(lo)) { lo = 0; hi = 1; }
  if (clip) { lo = Math.max(lo, clip[0]); hi = Math.min(hi, clip[1]); }
  const pad = 0.04 * (hi - lo || 1);
  return niceTicks(lo - pad, hi + pad, 5);
}

const GEOM = { L: 56, R: 10, T: 30, B: 34 };

function drawPlot(canvas, t, series, yr, ylabel, shade) {
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, { L, R, T, B } = GEOM;
  ctx.clearRect(0, 0, W, H);
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  canvas._plot = null;
  if (!t || t.length < 2) { ctx.fillStyle = "#999"; ctx.fillText("no data", W / 2 - 20, H / 2); return; }
  const [x0, x1] = xRange(t);
  const xr = niceTicks(x0, x1, 6);
  const px = (v) => L + (v - x0) / (x1 - x0) * (W - L - R);
  const py = (v) => T + (yr.hi - Math.min(Math.max(v, yr.lo), yr.hi)) / (yr.hi - yr.lo) * (H - T - B);
  ctx.font = "11px sans-serif"; ctx.lineWidth = 1;
  ctx.strokeStyle = "#e2e2e2"; ctx.fillStyle = "#444";
  for (const v of yr.ticks) {
    const y = py(v);
    ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(W - R, y); ctx.stroke();
    const txt = tickText(v, yr.step);
    ctx.fillText(txt, L - 6 - ctx.measureText(txt).width, y + 4);
  }
  for (const v of xr.ticks) {
    if (v < x0 - 1e-9 || v > x1 + 1e-9) continue;
    const x = px(v);
    ctx.beginPath(); ctx.moveTo(x, T); ctx.lineTo(x, H - B); ctx.stroke();
    const txt = tickText(v, xr.step);
    ctx.fillText(txt, x - ctx.measureText(txt).width / 2, H - B + 14);
  }
  const xlabel = "time (s)";
  ctx.fillText(xlabel, W - R - ctx.measureText(xlabel).width, H - 4);
  ctx.font = "bold 11px sans-serif"; ctx.fillText(ylabel, 4, 12); ctx.font = "11px sans-serif";
  if (shade) {  // where the slip controller is active
    ctx.fillStyle = "rgba(255, 190, 0, 0.13)";
    for (let i = 1; i < t.length; i++) if (shade[i] > 0.5 && t[i] >= x0 && t[i - 1] <= x1)
      ctx.fillRect(px(Math.max(t[i - 1], x0)), T, px(Math.min(t[i], x1)) - px(Math.max(t[i - 1], x0)) + 0.5, H - T - B);
  }
  ctx.save();
  ctx.beginPath(); ctx.rect(L, T, W - L - R, H - T - B); ctx.clip();
  for (const s of series) {
    ctx.strokeStyle = s.color; ctx.lineWidth = s.width || 1.2; ctx.globalAlpha = s.alpha || 1;
    ctx.setLineDash(s.dash || []);
    ctx.beginPath();
    let pen = false;
    for (let i = 0; i < t.length; i++) {
      const v = s.y[i];
      if (v === null || !isFinite(v) || t[i] < x0 - (x1 - x0) * 0.01 || t[i] > x1 + (x1 - x0) * 0.01) { pen = false; continue; }
      if (pen) ctx.lineTo(px(t[i]), py(v)); else { ctx.moveTo(px(t[i]), py(v)); pen = true; }
    }
    ctx.stroke();
  }
  ctx.restore(); ctx.setLineDash([]); ctx.globalAlpha = 1;
  ctx.strokeStyle = "#999"; ctx.strokeRect(L, T, W - L - R, H - T - B);
  // legend in the top margin, right-aligned: never over the data
  let lx = W - R;
  for (const s of series.slice().reverse()) {
    const w = ctx.measureText(s.label).width;
    lx -= w + 24;
    ctx.strokeStyle = s.color; ctx.lineWidth = Math.min(s.width || 1.2, 3); ctx.globalAlpha = s.alpha ? Math.max(s.alpha, 0.6) : 1;
    ctx.setLineDash(s.dash || []);
    ctx.beginPath(); ctx.moveTo(lx, T - 9); ctx.lineTo(lx + 16, T - 9); ctx.stroke();
    ctx.setLineDash([]); ctx.globalAlpha = 1;
    ctx.fillStyle = "#333"; ctx.fillText(s.label, lx + 19, T - 5);
  }
  if (view.hoverT !== null && view.hoverT >= x0 && view.hoverT <= x1) {
    ctx.strokeStyle = "#555"; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(px(view.hoverT), T); ctx.lineTo(px(view.hoverT), H - B); ctx.stroke();
  }
  canvas._plot = { t: t, series: series, x0: x0, x1: x1, px: px, W: W };
  Object.assign(canvas.dataset, {
    ylo: yr.lo, yhi: yr.hi, yticks: JSON.stringify(yr.ticks), x0: x0, x1: x1,
    xticks: JSON.stringify(xr.ticks.filter((v) => v >= x0 - 1e-9 && v <= x1 + 1e-9)),
    xlabel: xlabel, ylabel: ylabel, series: JSON.stringify(series.map((s) => s.label)),
  });
}

// The run of candidate c on manoeuvre m (0: the first; then the further --scenario ones).
function runOf(c, m) { return m === 0 ? c : ((c.others || [])[m - 1] || {}); }

// One slip canvas per further manoeuvre under each candidate, made once per set of manoeuvres.
function ensureExtraPanels(names) {
  for (const w of shown()) {
    const box = $(`extra-${w}`);
    if (box.dataset.names === names.join("|")) continue;
    box.dataset.names = names.join("|");
    box.innerHTML = names.map((n, j) => `<h3 class="manoeuvre">${n}</h3>` +
      `<canvas id="slip-m${j + 1}-${w}" data-manoeuvre="${n}" width="560" height="170"></canvas>`).join("");
    names.forEach((n, j) => attachPlotEvents($(`slip-m${j + 1}-${w}`)));
  }
}

// Every panel of A and B; A and B of one panel share one y scale (except B in the difference
// view, which has its own, centred on zero).
// Panels of one manoeuvre `m` for every candidate shown; `canvasId(w)` names the canvas.
function drawPanel(panel, m, canvasId, title) {
  const ws = shown(), runs = ws.map((w) => runOf(current[w], m));
  const ts = runs.map((r) => (r.traces || {}).t || []);
  const ss = ws.map((w) => panelSeries(panel, w, m));
  const t0 = ts.find((t) => t.length) || [];
  const shared = yRange(t0, view.mode === "diff" ? [ss[0]] : ss, panel.clip);
  ws.forEach((w, i) => {
    const diff = view.mode === "diff" && w !== "a";
    const yr = diff ? yRange(ts[i], [ss[i]], null) : shared;
    const label = diff && m === 0 ? `${title}, ${w.toUpperCase()} - A` : title;
    drawPlot($(canvasId(w)), ts[i], ss[i], yr, label, (runs[i].traces || {}).ctrl_active);
  });
}

function drawPlots() {
  if (!current) return;
  for (const panel of PANELS) drawPanel(panel, 0, (w) => `${panel.id}-${w}`, panel.ylabel);
  const more = (current.scenarios || []).slice(1);
  ensureExtraPanels(more);
  more.forEach((name, j) => drawPanel(PANELS[0], j + 1, (w) => `slip-m${j + 1}-${w}`,
                                      `${name}: ${PANELS[0].ylabel}`));
  $("zoom-reset").disabled = !view.zoom;
  $("zoom-info").textContent = view.zoom ? `zoom ${view.zoom[0].toFixed(2)}-${view.zoom[1].toFixed(2)} s` : "drag over a plot to zoom";
}

function plotTime(canvas, ev) {
  const p = canvas._plot;
  if (!p) return null;
  const r = canvas.getBoundingClientRect();
  const x = (ev.clientX - r.left) * canvas.width / r.width;
  return p.x0 + (x - GEOM.L) / (p.W - GEOM.L - GEOM.R) * (p.x1 - p.x0);
}

function hoverText(canvas, t) {
  const p = canvas._plot;
  let i = 0;
  while (i < p.t.length - 1 && p.t[i] < t) i++;
  const parts = p.series.map((s) => `${s.label} ${s.y[i] === null || s.y[i] === undefined ? "-" : Number(s.y[i]).toPrecision(4)}`);
  return `t = ${p.t[i].toFixed(3)} s · ` + parts.join(" · ");
}

let dragStart = null;
function attachPlotEvents(canvas) {
  canvas.addEventListener("mousedown", (ev) => { dragStart = plotTime(canvas, ev); });
  canvas.addEventListener("mousemove", (ev) => {
    const t = plotTime(canvas, ev);
    if (t === null) return;
    view.hoverT = t;
    drawPlots();
    const tip = $("hover");
    tip.textContent = hoverText(canvas, t);
    tip.style.display = "block";
    tip.style.left = `${Math.min(ev.pageX + 12, document.body.scrollWidth - 360)}px`;
    tip.style.top = `${ev.pageY + 14}px`;
  });
  canvas.addEventListener("mouseleave", () => { view.hoverT = null; $("hover").style.display = "none"; drawPlots(); });
  canvas.addEventListener("mouseup", (ev) => {
    const t = plotTime(canvas, ev);
    if (dragStart !== null && t !== null && Math.abs(t - dragStart) > 0.02 * (canvas._plot.x1 - canvas._plot.x0)) {
      view.zoom = [Math.min(dragStart, t), Math.max(dragStart, t)];
      drawPlots();
    }
    dragStart = null;
  });
  canvas.addEventListener("dblclick", () => { view.zoom = null; drawPlots(); });
}

function drawMetrics(which, keyMetrics) {
  const mine = (current[which].metrics || {}), other = (current[which === "a" ? "b" : "a"].metrics || {});
  const mark = which !== "a";
  // every key metric is "lower is better"; a difference above 1 % (relative) is highlighted
  $(`metrics-${which}`).innerHTML = keyMetrics.map(([key, label, scale, unit]) => {
    const v = mine[key], o = other[key];
    let cls = "", delta = "";
    if (v !== null && v !== undefined && o !== null && o !== undefined) {
      const d = (v - o) * scale, rel = Math.abs(v - o) / Math.max(Math.abs(v), Math.abs(o), 1e-12);
      if (rel > 0.01) cls = v < o ? "better" : "worse";
      if (mark) delta = `${d >= 0 ? "+" : ""}${d.toFixed(Math.abs(d) < 0.1 ? 3 : 2)}`;
    }
    return `<tr class="${cls}"><td>${label}</td><td class="v" data-metric="${key}">${v === null || v === undefined ? "-" : fmt(v * scale, 2)}</td>` +
      `<td>${unit}</td><td class="d" data-delta="${key}">${delta}</td></tr>`;
  }).join("");
  if (which !== "a") $(`metrics-${which}`).insertAdjacentHTML("afterbegin", `<tr class="head"><td></td><td></td><td></td><td class="d">${which.toUpperCase()} - A</td></tr>`);
}

function drawCandidate(which, c, keyMetrics) {
  $(`params-${which}`).textContent = paramText(c.params) + `  (sample ${c.sample})`;
  const lost = c.lost && c.lost.length ? `loses the car: ${c.lost.join(", ")}` : "";
  $(`diverged-${which}`).textContent = [c.diverged ? `diverged: ${c.diverged}` : "", lost]
    .filter((t) => t).join("; ");
  drawMetrics(which, keyMetrics);
  const acc = $(`acceptable-${which}`), uns = $(`unstable-${which}`);
  const lab = c.labels || { feasible: true, satisfactory: true, fixed: false };
  acc.checked = lab.satisfactory; uns.checked = !lab.feasible;
  acc.disabled = uns.disabled = !!lab.fixed;
}

function drawConvergence(s) {
  const c = s.convergence, canvas = $("convergence"), ctx = canvas.getContext("2d");
  const colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2"];
  const series = s.names.map((n, j) => ({ label: `${n} (0..1 of bounds)`, color: colors[j % colors.length], width: 1.5,
    y: c[n].map((v) => (v - s.lower[j]) / (s.upper[j] - s.lower[j])) }));
  if (c.k.length < 2) { ctx.clearRect(0, 0, canvas.width, canvas.height); ctx.fillText("after two answers", 200, 100); return; }
  const saved = view.zoom, hover = view.hoverT;
  view.zoom = null; view.hoverT = null;
  drawPlot(canvas, c.k, series, niceTicks(0, 1, 4), "best parameters, scaled (-)", null);
  view.zoom = saved; view.hoverT = hover;
}

function drawSummary(s) {
  $("session").textContent = `${s.session} · ${(s.scenarios || [s.scenario]).join(" + ")}`;
  $("best").textContent = s.best ? `${paramText(s.best.params)} (sample ${s.best.sample})` : "none yet";
  const rows = s.history.slice().reverse().map((h) =>
    `<tr><td>${h.question || h.k}</td><td>${paramText(h.a)}</td><td>${paramText(h.b)}</td><td>${h.answer}</td>` +
    `<td>${h.b_feasible ? (h.b_satisfactory ? "ok" : "not acceptable") : "unstable"}</td></tr>`);
  document.querySelector("#history tbody").innerHTML = rows.join("");
  drawConvergence(s);
}

function setBusy(b) {
  busy = b;
  for (const id of ["btn-a", "btn-b", "btn-c", "btn-same"]) $(id).disabled = b;
}

// The answer buttons: A better / about the same / B better, or, with three runs, the best of
// A, B and C (the API's pref "A", "B", "C" or "same").
function showButtons(three) {
  const word = three ? "best" : "better";
  $("btn-a").innerHTML = `A ${word} <kbd>a</kbd>`;
  $("btn-b").innerHTML = `B ${word} <kbd>b</kbd>`;
  $("btn-c").innerHTML = `C ${word} <kbd>c</kbd>`;
  $("btn-c").hidden = !three;
  $("btn-same").innerHTML = three ? "none stands out <kbd>s</kbd>" : "about the same <kbd>s</kbd>";
}

function render(s) {
  drawSummary(s);
  if (s.status === "done") {
    current = null;
    $("progress").textContent = `done: ${s.answered} of ${s.iterations} comparisons`;
    $("status").textContent = "session complete";
    setBusy(true);
    return;
  }
  $("progress").textContent = `comparison ${s.k} of ${s.iterations}` + (s.c ? " (three runs)" : "");
  $("progress").dataset.k = s.k;
  $("cand-c").hidden = !s.c;
  $("pair").classList.toggle("three", !!s.c);
  if (s.status !== "ready") {
    $("status").textContent = "simulating...";
    $(`params-a`).textContent = paramText(s.a.params);
    $(`params-b`).textContent = paramText(s.b.params);
    if (s.c) $(`params-c`).textContent = paramText(s.c.params);
    setBusy(true);
    schedulePoll(150);
    return;
  }
  const fresh = !current || current.k !== s.k;
  current = s;
  if (fresh) view.zoom = null;
  showButtons(!!s.c);
  $("status").textContent = "";
  $("role-a").textContent = s.best ? "current best" : "first sample (no best yet)";
  drawCandidate("a", s.a, s.key_metrics);
  drawCandidate("b", s.b, s.key_metrics);
  if (s.c) drawCandidate("c", s.c, s.key_metrics);
  drawPlots();
  setBusy(false);
  document.body.dataset.ready = String(s.k);
}

function schedulePoll(ms) {
  if (pollTimer) clearTimeout(pollTimer);
  pollTimer = setTimeout(refresh, ms);
}

async function refresh() {
  pollTimer = null;
  try {
    const r = await fetch("/api/state", { cache: "no-store" });
    const s = await r.json();
    if (!r.ok) throw new Error(s.error || r.statusText);
    $("error").textContent = "";
    render(s);
  } catch (e) {
    $("error").textContent = `cannot reach the tuning server (${e.message}); retrying`;
    schedulePoll(1000);
  }
}

function labelsOf(which) {
  return { unstable: $(`unstable-${which}`).checked, acceptable: $(`acceptable-${which}`).checked };
}

async function answer(pref) {
  if (busy || !current) return;
  if (pref === "C" && !current.c) return;
  const body = { k: current.k, pref: pref, b: labelsOf("b") };
  if (current.c) body.c = labelsOf("c");
  if (!current.a.labels || !current.a.labels.fixed) body.a = labelsOf("a");
  setBusy(true);
  document.body.dataset.ready = "";
  $("status").textContent = "saving...";
  try {
    const r = await fetch("/api/answer", {
      method: "POST", cache: "no-store",
      headers: { "Content-Type": "application/json", "X-Wheelslip-Token": TOKEN },
      body: JSON.stringify(body),
    });
    const res = await r.json();
    if (r.status === 403 && /token/i.test(res.error || "")) { location.reload(); return; }
    if (!r.ok) { $("error").textContent = res.error || r.statusText; }
  } catch (e) {
    $("error").textContent = `answer not confirmed (${e.message}); reloading the state`;
  }
  current = null;
  refresh();
}

for (const panel of PANELS) for (const w of ["a", "b", "c"]) attachPlotEvents($(`${panel.id}-${w}`));
document.querySelectorAll('input[name="view"]').forEach((r) => r.addEventListener("change", () => {
  view.mode = r.value; drawPlots();
}));
$("zoom-reset").addEventListener("click", () => { view.zoom = null; drawPlots(); });

document.querySelectorAll("#answer button").forEach((b) => b.addEventListener("click", () => answer(b.dataset.pref)));

document.addEventListener("keydown", (ev) => {
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const k = ev.key;
  if (k === "o" || k === "d" || k === "n") {  // views: n side by side, o overlay, d difference
    const v = { n: "side", o: "overlay", d: "diff" }[k];
    $(`view-${v}`).checked = true; view.mode = v; drawPlots(); ev.preventDefault(); return;
  }
  if (k === "Escape") { view.zoom = null; drawPlots(); ev.preventDefault(); return; }
  if (k === "a") answer("A");
  else if (k === "c" && current && current.c) answer("C");
  else if (k === "b") answer("B");
  else if (k === "s" || k === "=") answer("same");
  else if (k === "u") toggle("unstable-b");
  else if (k === "x") toggle("acceptable-b");
  else if (k === "U") toggle("unstable-a");
  else if (k === "X") toggle("acceptable-a");
  else if (k === "i") toggle("unstable-c");
  else if (k === "v") toggle("acceptable-c");
  else return;
  ev.preventDefault();
});

function toggle(id) {
  const el = $(id);
  if (!el.disabled) el.checked = !el.checked;
}

refresh();

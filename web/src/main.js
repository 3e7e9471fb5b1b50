// The workbench page: the editor, the live pictures, runs with their plots, measures and audit,
// parameter sliders and the animation of the last run on the pictures.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import "./style.css";
import * as api from "./api.js";
import { createEditor, setText } from "./editor.js";
import { formatSI, formatWritten } from "./format.js";

const $ = (id) => document.getElementById(id);
const state = {
  file: null,
  text: "",
  outline: null,
  valid: false,
  view: "circuit",
  pictures: {}, // view -> SVG text of the current valid model
  drawnFor: {}, // view -> the text it was drawn from
  run: null, // { id, source }
  result: null,
  previous: null,
  sets: {}, // parameter -> value text, from the sliders
  pendingRun: false,
  slidMark: null, // when the last slider move happened (performance.now())
  frame: 0,
  playing: false,
};

function status(text, kind = "") {
  const s = $("status");
  s.textContent = text;
  s.className = kind;
}

// ----- files -----

async function openFile(file) {
  const m = await api.model(file);
  state.file = m.file;
  state.sets = {};
  state.previous = null;
  state.result = null;
  state.fresh = true;
  $("sliders").dataset.names = "";
  setText(editor, m.text);
  $("file").value = m.file;
  status(`opened ${m.file}`);
}

async function saveFile() {
  try {
    const r = await api.save(state.file, editor.state.doc.toString());
    status(`saved ${r.file} (the previous text is in ${r.backup})`, "ok");
  } catch (e) {
    status(`not saved: ${e.message}`, "bad");
  }
}

function download(name, type, data) {
  const url = URL.createObjectURL(data instanceof Blob ? data : new Blob([data], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

const stem = () => (state.file || "model.json").replace(/\.json$/, "").replace(/.*\//, "");

function downloadSvg() {
  const svg = state.pictures[state.view];
  if (svg) download(`${stem()}-${state.view}.svg`, "image/svg+xml", svg);
}

function downloadPng() {
  const svg = state.pictures[state.view];
  if (!svg) return;
  const img = new Image();
  img.onload = () => {
    const c = document.createElement("canvas");
    c.width = img.naturalWidth * 2;
    c.height = img.naturalHeight * 2;
    const g = c.getContext("2d");
    g.scale(2, 2);
    g.drawImage(img, 0, 0);
    c.toBlob((b) => download(`${stem()}-${state.view}.png`, "image/png", b));
  };
  img.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(svg)}`;
}

function csvCell(s) {
  const t = String(s);
  return /[",\n]/.test(t) ? `"${t.replace(/"/g, '""')}"` : t;
}

function downloadCsv() {
  const r = state.result;
  if (!r) return;
  const lines = [];
  for (const v of r.variants.filter((v) => v.times)) {
    const cols = v.columns.map((c, i) => [c, i]).filter(([c]) => c.declared);
    lines.push(["variant", "t [s]", ...cols.map(([c]) => `${c.name} [${c.unit}]`)].map(csvCell).join(","));
    v.times.forEach((t, k) => {
      lines.push([v.variant || "base", t, ...cols.map(([, i]) => v.values[i][k])].map(csvCell).join(","));
    });
  }
  download(`${stem()}-${r.analysis}.csv`, "text/csv", lines.join("\n") + "\n");
}

// ----- checking, outline, pictures -----

function showProblems(answer) {
  const ul = $("problems");
  ul.replaceChildren();
  for (const d of answer.diagnostics) {
    const li = document.createElement("li");
    li.className = d.severity;
    li.dataset.code = d.code;
    if (d.line) li.dataset.line = d.line;
    const where = d.line ? `${d.file ? d.file + ":" : ""}line ${d.line}:${d.column} ` : "";
    li.textContent = `${where}${d.severity} ${d.code}: ${d.message}${d.help ? ` (help: ${d.help})` : ""}`;
    if (d.line && !d.file) {
      li.onclick = () => {
        const line = editor.state.doc.line(Math.min(d.line, editor.state.doc.lines));
        editor.dispatch({ selection: { anchor: Math.min(line.from + d.column - 1, line.to) }, scrollIntoView: true });
        editor.focus();
      };
    }
    ul.append(li);
  }
  const errors = answer.diagnostics.filter((d) => d.severity === "error").length;
  ul.dataset.errors = errors;
}

function onChecked(answer, text) {
  state.text = text;
  state.valid = answer.valid;
  showProblems(answer);
  document.body.dataset.valid = answer.valid;
  if (!answer.valid) {
    status(`${answer.diagnostics.filter((d) => d.severity === "error").length} error(s): the pictures show the last valid model`, "bad");
    return;
  }
  status("valid", "ok");
  const firstOutline = !state.outline || state.outline.name !== answer.outline.name || state.fresh;
  state.outline = answer.outline;
  fillRunBar(firstOutline);
  fillSliders();
  state.pictures = {};
  showView();
  // A model just opened is run once, so that its plots and measures are there.
  if (state.fresh) {
    state.fresh = false;
    if ($("analysis").value) startRun();
  }
}

async function showView() {
  const view = state.view;
  const box = $("view");
  const text = state.text;
  if (!state.valid) return;
  if (state.drawnFor[view] === text && state.pictures[view]) {
    box.dataset.view = view;
    return;
  }
  try {
    if (view === "equations" || view === "reduced") {
      const eq = await api.equations(text, state.file, view === "reduced");
      if (state.view !== view) return;
      const pre = document.createElement("pre");
      pre.className = "equations";
      pre.textContent = eq;
      box.replaceChildren(pre);
      state.pictures[view] = null;
    } else {
      const svg = await api.draw(text, state.file, view);
      if (state.view !== view || state.text !== text) return;
      box.innerHTML = svg;
      state.pictures[view] = svg;
      paintFrame();
    }
    state.drawnFor[view] = text;
    box.dataset.view = view;
  } catch (e) {
    box.textContent = e.message;
  }
}

function selectView(view) {
  state.view = view;
  for (const b of document.querySelectorAll("#tabs [data-view]")) b.classList.toggle("on", b.dataset.view === view);
  state.drawnFor[view] = null;
  showView();
}

// ----- the run bar -----

function fillRunBar(fresh) {
  const o = state.outline;
  const sel = $("analysis");
  const keep = sel.value;
  sel.replaceChildren(
    ...o.analyses.map((a) => {
      const opt = document.createElement("option");
      opt.value = a.name;
      opt.textContent = `${a.name}${a.kind !== "transient" ? ` (${a.kind})` : a.periodic ? " (periodic)" : ""}`;
      opt.disabled = a.kind !== "transient";
      return opt;
    }),
  );
  const transients = o.analyses.filter((a) => a.kind === "transient").map((a) => a.name);
  sel.value = transients.includes(keep) ? keep : transients[0] || "";
  const box = $("variants");
  const checked = new Set([...box.querySelectorAll("input:checked")].map((i) => i.value));
  const names = ["base", ...o.variants];
  box.replaceChildren(
    ...names.map((name) => {
      const label = document.createElement("label");
      const input = document.createElement("input");
      input.type = "checkbox";
      input.value = name;
      input.checked = fresh ? name === "base" && o.variants.length === 0 || (o.variants.length > 0 && name === o.variants[0]) : checked.has(name);
      label.append(input, ` ${name}`);
      return label;
    }),
  );
  $("run").disabled = !sel.value;
}

function chosenVariants() {
  return [...$("variants").querySelectorAll("input:checked")].map((i) => i.value);
}

async function startRun() {
  if (!state.valid) {
    status("the model has errors: fix them to run it", "bad");
    return;
  }
  if (state.run) {
    // A slider moved during a run: run again with the newest values when it ends.
    state.pendingRun = true;
    return;
  }
  const variants = chosenVariants();
  const body = {
    text: state.text,
    file: state.file,
    analysis: $("analysis").value,
    variants: variants.length === 1 && variants[0] === "base" ? [] : variants,
    set: { ...state.sets },
  };
  let started;
  try {
    started = await api.startRun(body);
  } catch (e) {
    status(`cannot run: ${e.message}`, "bad");
    return;
  }
  const id = started.id;
  state.run = { id };
  $("cancel").disabled = false;
  $("progress").value = 0;
  document.body.dataset.running = "true";
  const source = new EventSource(`/api/run/${id}/events`);
  state.run.source = source;
  source.addEventListener("progress", (e) => {
    $("progress").value = JSON.parse(e.data).fraction;
  });
  source.addEventListener("done", async () => {
    source.close();
    const result = await api.runResult(id);
    state.run = null;
    $("cancel").disabled = true;
    $("progress").value = 1;
    document.body.dataset.running = "false";
    showResult(result);
    if (state.pendingRun) {
      state.pendingRun = false;
      startRun();
    }
  });
  source.onerror = () => {
    if (state.run && state.run.id === id) status("lost the run's progress; its result may still come", "bad");
  };
}

function cancelRun() {
  if (state.run) api.cancelRun(state.run.id);
}

// ----- results -----

function showResult(r) {
  if (state.result && state.result.analysis === r.analysis) state.previous = state.result;
  else state.previous = null;
  state.result = r;
  $("dl-csv").disabled = false;
  const failed = r.variants.filter((v) => v.state !== "done");
  const wall = `${(r.wall_time_s * 1000).toFixed(0)} ms`;
  let took = "";
  if (state.slidMark !== null) {
    const ms = performance.now() - state.slidMark;
    took = `, ${ms.toFixed(0)} ms after the slider moved`;
    document.body.dataset.sliderLatencyMs = ms.toFixed(0);
    state.slidMark = null;
  }
  if (r.state === "cancelled") status(`cancelled (${wall}): what was computed is shown`, "bad");
  else if (failed.length) status(`${failed.map((v) => `${v.variant || "base"}: ${v.error || v.failure}`).join("; ")}`, "bad");
  else status(`ran ${r.analysis} in ${wall}${took}`, "ok");
  fillOutputs();
  showMeasures();
  showAudit();
  plot();
  const first = r.variants.find((v) => v.times);
  const cursor = $("cursor");
  cursor.max = first ? first.times.length - 1 : 0;
  if (+cursor.value > +cursor.max) cursor.value = cursor.max;
  state.frame = +cursor.value;
  paintFrame();
  document.body.dataset.runs = String(+(document.body.dataset.runs || 0) + 1);
}

function fillOutputs() {
  const sel = $("output");
  const keep = sel.value;
  const first = state.result.variants.find((v) => v.columns);
  if (!first) return;
  const names = first.columns.filter((c) => c.declared).map((c) => c.name);
  const extra = first.columns.filter((c) => !c.declared).map((c) => c.name);
  sel.replaceChildren(
    ...[...names, ...extra].map((n) => {
      const o = document.createElement("option");
      o.value = n;
      o.textContent = n;
      return o;
    }),
  );
  sel.value = names.includes(keep) || extra.includes(keep) ? keep : names[0] || extra[0];
}

function variantLabel(v) {
  return v.variant || "base";
}

function showMeasures() {
  const r = state.result;
  const t = $("measures");
  const vs = r.variants;
  const prev = state.previous;
  const head = document.createElement("tr");
  head.append(...["measure", ...vs.map(variantLabel)].map((s) => Object.assign(document.createElement("th"), { textContent: s })));
  const rows = [head];
  const names = [];
  for (const v of vs) for (const m of v.measures || []) if (!names.includes(m.name)) names.push(m.name);
  for (const name of names) {
    const tr = document.createElement("tr");
    tr.append(Object.assign(document.createElement("th"), { textContent: name }));
    for (const v of vs) {
      const td = document.createElement("td");
      const m = (v.measures || []).find((x) => x.name === name);
      td.dataset.measure = name;
      td.dataset.variant = variantLabel(v);
      if (m) {
        td.dataset.value = m.value;
        td.textContent = formatSI(typeof m.value === "number" ? m.value : NaN, m.unit);
        td.title = `${m.stat} over t = ${formatSI(m.from, "s")} .. ${formatSI(m.to, "s")}`;
        const pv = prev && prev.variants.find((x) => variantLabel(x) === variantLabel(v));
        const pm = pv && (pv.measures || []).find((x) => x.name === name);
        if (pm && pm.value !== m.value) {
          const span = document.createElement("span");
          span.className = "previous";
          span.textContent = ` (was ${formatSI(pm.value, pm.unit)})`;
          td.append(span);
        }
      }
      tr.append(td);
    }
    rows.push(tr);
  }
  t.replaceChildren(...rows);
}

const COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];

function showAudit() {
  const box = $("audit");
  box.replaceChildren();
  for (const [k, v] of state.result.variants.entries()) {
    const a = v.audit;
    if (!a || !(a.supplied > 0)) continue;
    const row = document.createElement("div");
    row.className = "audit-row";
    row.dataset.variant = variantLabel(v);
    const label = document.createElement("div");
    label.className = "audit-label";
    label.textContent = `${variantLabel(v)}: ${formatSI(a.supplied, "W")} supplied`;
    const bar = document.createElement("div");
    bar.className = "audit-bar";
    a.lines
      .filter((l) => l.role !== "supplies" && l.power > 1e-6 * a.supplied)
      .forEach((l, i) => {
        const seg = document.createElement("div");
        seg.className = "audit-seg";
        seg.style.width = `${Math.max(0, (100 * l.power) / a.supplied)}%`;
        seg.style.background = COLOURS[i % COLOURS.length];
        seg.title = `${l.component} (${l.kind}): ${formatSI(l.power, "W")}`;
        seg.textContent = l.power / a.supplied > 0.12 ? l.component : "";
        bar.append(seg);
      });
    row.append(label, bar);
    box.append(row);
    void k;
  }
}

let chart = null;

function seriesOf(result, name) {
  return (result ? result.variants : [])
    .filter((v) => v.columns)
    .map((v) => {
      const i = v.columns.findIndex((c) => c.name === name);
      return i < 0 ? null : { label: variantLabel(v), t: v.times, y: v.values[i], unit: v.columns[i].unit };
    })
    .filter(Boolean);
}

function plot() {
  const name = $("output").value;
  const now = seriesOf(state.result, name);
  const before = seriesOf(state.previous, name);
  const box = $("plot");
  if (chart) chart.destroy();
  chart = null;
  if (!now.length) return;
  const all = [...now, ...before];
  const data = uPlot.join(all.map((s) => [s.t, s.y.map((x) => (x === null ? null : x))]));
  const unit = now[0].unit;
  const series = [
    { label: "t", value: (u, v) => (v === null ? "–" : formatSI(v, "s")) },
    ...now.map((s, i) => ({
      label: `${s.label}`,
      stroke: COLOURS[i % COLOURS.length],
      width: 1.5,
      spanGaps: true,
      value: (u, v) => (v === null ? "–" : formatSI(v, unit)),
    })),
    ...before.map((s, i) => ({
      label: `${s.label} (previous)`,
      stroke: COLOURS[i % COLOURS.length] + "55",
      width: 1,
      dash: [4, 3],
      spanGaps: true,
      value: (u, v) => (v === null ? "–" : formatSI(v, unit)),
    })),
  ];
  const width = Math.max(300, box.clientWidth || 500);
  chart = new uPlot(
    {
      width,
      height: 220,
      series,
      scales: { x: { time: false } },
      axes: [
        { label: "t [s]", values: (u, ticks) => ticks.map((v) => formatSI(v, "s", 3)) },
        { label: `${name} [${unit}]`, size: 70, values: (u, ticks) => ticks.map((v) => formatSI(v, unit, 3)) },
      ],
      cursor: { drag: { x: true, y: false } },
      hooks: { draw: [drawCursorLine] },
    },
    data,
    box,
  );
}

// The animation's time on the plot.
function drawCursorLine(u) {
  const first = state.result && state.result.variants.find((v) => v.times);
  if (!first) return;
  const t = first.times[state.frame];
  if (t === undefined) return;
  const x = u.valToPos(t, "x", true);
  const g = u.ctx;
  g.save();
  g.strokeStyle = "#c0392b";
  g.lineWidth = 1;
  g.beginPath();
  g.moveTo(x, u.bbox.top);
  g.lineTo(x, u.bbox.top + u.bbox.height);
  g.stroke();
  g.restore();
}

// ----- sliders -----

function fillSliders() {
  const box = $("sliders");
  const params = state.outline.parameters.filter((p) => p.unit && Number.isFinite(p.value) && p.value !== 0);
  const same = box.dataset.names === params.map((p) => p.name).join(",");
  if (same) return;
  box.dataset.names = params.map((p) => p.name).join(",");
  box.replaceChildren(
    ...params.map((p) => {
      const row = document.createElement("div");
      row.className = "slider";
      row.dataset.parameter = p.name;
      const label = document.createElement("label");
      label.textContent = p.name;
      label.title = `as written: ${p.text}`;
      const input = document.createElement("input");
      input.type = "range";
      // A factor of 4 either way, on a logarithmic scale, the written value in the middle.
      input.min = -1;
      input.max = 1;
      input.step = 0.01;
      input.value = 0;
      input.name = p.name;
      const shown = document.createElement("span");
      shown.className = "value";
      shown.textContent = formatWritten(p.value, p.written, p.unit);
      const reset = document.createElement("button");
      reset.textContent = "reset";
      reset.onclick = () => {
        input.value = 0;
        delete state.sets[p.name];
        shown.textContent = formatWritten(p.value, p.written, p.unit);
        slid();
      };
      input.addEventListener("input", () => {
        const v = p.value * Math.pow(4, +input.value);
        shown.textContent = formatWritten(v, p.written, p.unit);
        state.sets[p.name] = `${v} ${p.unit}`;
        slid();
      });
      row.append(label, input, shown, reset);
      return row;
    }),
  );
}

function slid() {
  state.slidMark = performance.now();
  startRun();
}

// ----- animation -----

// Per component, the value its picture is coloured by: its through variable (force, current,
// torque), else its power.
const THROUGH = ["f", "i", "tau", "fx", "power"];

function columnOf(v, name) {
  const i = v.columns.findIndex((c) => c.name === name);
  return i < 0 ? null : v.values[i];
}

// Positions from velocities (trapezoids over the samples), for the mechanical sketch.
function displacement(v, name) {
  const vel = columnOf(v, `${name}.v`);
  if (!vel) return null;
  const x = [0];
  for (let k = 1; k < vel.length; k++) x.push(x[k - 1] + 0.5 * (vel[k] + vel[k - 1]) * (v.times[k] - v.times[k - 1]));
  return x;
}

function colour(x) {
  // -1 blue .. 0 grey .. 1 red
  const c = Math.max(-1, Math.min(1, x));
  const r = c > 0 ? 200 : 120 - 80 * -c;
  const b = c < 0 ? 200 : 120 - 80 * c;
  const g = 120 - 80 * Math.abs(c);
  return `rgb(${r | 0},${g | 0},${b | 0})`;
}

function paintFrame() {
  const r = state.result;
  const box = $("view");
  const svg = box.querySelector("svg");
  const first = r && r.variants.find((v) => v.times);
  if (!svg || !first) return;
  const k = Math.min(state.frame, first.times.length - 1);
  $("cursor-time").textContent = `t = ${formatSI(first.times[k], "s")}`;
  const mechanical = state.view === "mechanical";
  for (const g of svg.querySelectorAll("g[data-component]")) {
    const name = g.dataset.component;
    if (mechanical) {
      first.__disp = first.__disp || {};
      if (!(name in first.__disp)) {
        const x = displacement(first, name);
        let scale = 0;
        if (x) {
          const mid = (Math.max(...x) + Math.min(...x)) / 2;
          const amp = (Math.max(...x) - Math.min(...x)) / 2 || 1;
          scale = 25 / amp;
          first.__disp[name] = x.map((d) => (d - mid) * scale);
        } else first.__disp[name] = null;
      }
      const d = first.__disp[name];
      if (d) {
        g.setAttribute("transform", `translate(${d[k].toFixed(2)},0)`);
        g.classList.add("moving");
      }
    }
    let values = null;
    for (const t of THROUGH) {
      values = columnOf(first, `${name}.${t}`);
      if (values) break;
    }
    if (!values) continue;
    let max = 0;
    for (const x of values) if (Math.abs(x) > max) max = Math.abs(x);
    g.style.setProperty("--flow", colour(max ? values[k] / max : 0));
    g.classList.add("flowing");
  }
  // Nodes by their across value: the label of each (`cut (v)`) on a chip of its colour.
  if (!mechanical) {
    for (const t of svg.querySelectorAll("text")) {
      const m = /^(\S+) \((v|w|T)\)$/.exec(t.textContent);
      const node = m && (first.nodes || []).find((n) => n.name === m[1]);
      const values = node && node.across && columnOf(first, node.across);
      if (!values) continue;
      let max = 0;
      for (const x of values) if (Math.abs(x) > max) max = Math.abs(x);
      t.classList.add("across");
      t.dataset.node = node.name;
      t.style.setProperty("--across", colour(max ? values[k] / max : 0));
    }
  }
  if (chart) chart.redraw(false, false);
}

function play() {
  state.playing = !state.playing;
  $("play").textContent = state.playing ? "❚❚" : "▶";
  const first = state.result && state.result.variants.find((v) => v.times);
  if (!first) {
    state.playing = false;
    $("play").textContent = "▶";
    return;
  }
  const step = () => {
    if (!state.playing) return;
    const n = first.times.length;
    state.frame = (state.frame + 1) % n;
    $("cursor").value = state.frame;
    paintFrame();
    requestAnimationFrame(step);
  };
  requestAnimationFrame(step);
}

// ----- start -----

let editor = null;

// Every uncaught error, for the browser tests to find.
window.workbenchErrors = [];
window.addEventListener("error", (e) => window.workbenchErrors.push(String(e.message)));
window.addEventListener("unhandledrejection", (e) => window.workbenchErrors.push(String(e.reason)));

async function start() {
const schema = await api.schema().catch(() => ({}));
editor = createEditor($("editor"), {
  schema,
  check: (text) => api.check(text, state.file),
  onChecked,
});

for (const b of document.querySelectorAll("#tabs [data-view]")) b.onclick = () => selectView(b.dataset.view);
$("file").onchange = () => openFile($("file").value);
$("save").onclick = saveFile;
$("run").onclick = startRun;
$("cancel").onclick = cancelRun;
$("output").onchange = plot;
$("dl-csv").onclick = downloadCsv;
$("dl-svg").onclick = downloadSvg;
$("dl-png").onclick = downloadPng;
$("play").onclick = play;
$("cursor").oninput = () => {
  state.frame = +$("cursor").value;
  paintFrame();
};
$("variants").onchange = () => state.valid && startRun();
$("analysis").onchange = () => {
  state.previous = null;
};

const listing = await api.files();
$("file").replaceChildren(
  ...listing.files.map((f) => Object.assign(document.createElement("option"), { value: f, textContent: f })),
);
const wanted = new URLSearchParams(location.search).get("file") || listing.open;
if (wanted) await openFile(wanted);

// For the browser tests and the curious: the page's parts.
window.workbench = { editor, state, setText: (t) => setText(editor, t), run: startRun, selectView };
}

start().catch((e) => status(`the workbench could not start: ${e.message}`, "bad"));

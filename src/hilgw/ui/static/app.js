// The operator station's page: hall, mnemonic, trends, channels, commands, events,
// protocols. One WebSocket brings what changed; pages are drawn from the state below.
"use strict";

const STATUS_BITS = [[1, "NE43 low"], [2, "NE43 high"], [4, "saturated"], [8, "stale"]];
const SPANS_S = [10, 30, 60, 300, 600];
const MAX_TRENDS = 12;
// The mnemonic's readouts, level bars and actuator states refresh at 2 Hz, all from one
// snapshot, as SCADA screens do: a digit that changes ten times a second cannot be read,
// and in Blink every changed SVG text is laid out and repainted again. Measured by
// benchmarks/ui.py (two pages, 12 trends and the mnemonic on screen, 2 cores): at 10 Hz
// the page drew 11-19 frames/s, at 2 Hz 35-41. A reading that crosses a limit, the trip
// banner and "lost" show at once.
const MNEMONIC_REFRESH_MS = 500;

const state = {
  config: { read_only: true, modes: {} },
  hall: [],
  bench: null,      // {id, name, channels, ...} of the page's bench
  benchRetry: 0,    // the timer that asks again for a bench not discovered yet
  live: null,       // newest values of that bench
  events: [],
  route: { page: "hall", bench: null, params: {} },
  charts: [],
  spectrum: null,
  ws: null,
  wsUp: false,
};
// what the page measured, for bench/ui.py: frames drawn, sample-to-screen latencies
window.hilgwStats = { frames: 0, latencies_ms: [], draws: 0, spectra: 0 };

const $ = (sel, root = document) => root.querySelector(sel);
const el = (tag, attrs = {}, ...children) => {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") node.className = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v);
  }
  for (const child of children) node.append(child instanceof Node ? child : String(child));
  return node;
};

function fmt(v, unit = "") {
  return (v === null || v === undefined ? "—" : formatNumber(v)) + (unit ? " " + unit : "");
}

function bitsText(bits) {
  return STATUS_BITS.filter(([b]) => bits & b).map(([, n]) => n).join(", ") || "ok";
}

function operatorName() { return $("#operator").value.trim(); }

// -- routing --

function parseRoute() {
  const [path, query] = location.hash.replace(/^#\/?/, "").split("?");
  const parts = path.split("/").filter(Boolean);
  const params = Object.fromEntries(new URLSearchParams(query || ""));
  if (parts[0] === "bench" && parts[1]) return { page: parts[2] || "mnemonic", bench: parts[1], params };
  if (parts[0] === "protocol" && parts[1]) return { page: "protocol", bench: null, run: parts[1], params };
  return { page: parts[0] || "hall", bench: null, params };
}

async function route() {
  state.route = parseRoute();
  const r = state.route;
  state.charts = [];
  state.spectrum = null;
  state.channelCells = null;
  document.querySelectorAll("#nav a").forEach((a) => a.classList.toggle("active", a.dataset.page === r.page));
  $("#bench-nav").classList.toggle("hidden", !r.bench);
  if (r.bench) {
    document.querySelectorAll("#bench-nav a").forEach((a) => { a.href = `#/bench/${r.bench}/${a.dataset.page}`; });
    $("#nav-commands").classList.toggle("hidden", state.config.read_only);
    const known = state.bench && state.bench.id === r.bench && (state.bench.channels || []).length;
    if (!known) await loadBench(r.bench);
  }
  const main = $("#main");
  main.replaceChildren();
  main.dataset.page = r.page;
  const page = PAGES[r.page] || PAGES.hall;
  await page(main, r);
  sendWatch();
  // a bench the station has not finished discovering (no channels yet): asked again
  // each second and the page drawn anew once they are there, never left without controls
  if (r.bench && !(state.bench.channels || []).length) {
    clearTimeout(state.benchRetry);
    state.benchRetry = setTimeout(() => {
      if (state.route && state.route.bench === r.bench && state.route.page === r.page) route();
    }, 1000);
  }
}

async function loadBench(id) {
  state.events = [];  // another bench: none of the last one's events (the push brings this one's)
  state.live = null;
  const response = await fetch(`/api/benches/${encodeURIComponent(id)}`);
  if (!response.ok) { state.bench = { id, name: id, channels: [] }; return; }
  state.bench = await response.json();
  state.events = state.bench.events || [];
  $("#bench-title").textContent = state.bench.name;
}

function sendWatch() {
  if (!state.ws || state.ws.readyState !== 1) return;
  const trend = [];
  for (const chart of state.charts) for (const c of chart.channels) if (!trend.includes(c.name)) trend.push(c.name);
  state.ws.send(JSON.stringify({
    type: "watch", bench: state.route.bench, trend,
    spectrum: state.spectrum ? state.spectrum.channel : null,
  }));
}

// -- the WebSocket --

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  state.ws = ws;
  ws.onopen = () => { state.wsUp = true; showLink(); sendWatch(); };
  ws.onclose = () => { state.wsUp = false; showLink(); setTimeout(connect, 1000); };
  ws.onmessage = (m) => onTick(JSON.parse(m.data));
}

function showLink() {
  const link = $("#link");
  link.textContent = state.wsUp ? "connected" : "offline";
  link.className = "link " + (state.wsUp ? "up" : "down");
}

function onTick(msg) {
  if (msg.hall) { state.hall = msg.hall; onHall(); }
  if (msg.bench && state.route.bench === msg.bench.id) { state.live = msg.bench; onValues(); }
  if (msg.trend && state.route.bench === msg.trend.id) onTrend(msg.trend);
  if (msg.events && msg.events_bench === state.route.bench) onEvents(msg.events);
  if (msg.spectrum && state.spectrum) state.spectrum.chart.set(msg.spectrum);
}

function benchRow(id) { return state.hall.find((b) => b.id === id); }

function onHall() {
  if (state.route.page === "hall") renderHallTable();
  const row = state.route.bench ? benchRow(state.route.bench) : null;
  const tripped = state.hall.filter((b) => b.state === "tripped");
  const banner = $("#banner");
  const shown = row ? (row.state === "tripped" ? [row] : []) : tripped;
  banner.classList.toggle("hidden", shown.length === 0);
  banner.replaceChildren();
  for (const b of shown) {
    const s = b.status || {};
    const cause = s.trip_cause || (s.watchdog_fired ? "controller watchdog" : "trip");
    banner.append(el("span", { class: "trip" }, `TRIP ${b.name}: ${cause}`));
    if (!state.config.read_only) {
      banner.append(el("button", { id: "trip-reset-banner", onclick: () => confirmAndSend(b.id, "trip_reset", {}) }, "Reset trip"));
    }
  }
  if (row && state.route.bench) $("#bench-title").textContent = `${row.name} · ${row.state}`;
  if (row && row.state === "lost") { const m = $("#mnemonic"); if (m) m.classList.add("lost"); }
}

// -- hall --

function stateLabel(b) {
  return { waiting: "waiting for controller", running: "running", tripped: "tripped", lost: "lost" }[b.state] || b.state;
}

function renderHallTable() {
  const body = $("#hall-body");
  if (!body) return;
  body.replaceChildren();
  for (const b of state.hall) {
    const s = b.status || {};
    body.append(el("tr", { class: `bench state-${b.state}`, "data-bench": b.id, onclick: () => { location.hash = `#/bench/${b.id}/mnemonic`; } },
      el("td", {}, b.id), el("td", {}, b.name),
      el("td", { class: "state" }, stateLabel(b)),
      el("td", {}, `${s.governor_mode ?? "?"} / ${s.dyno_mode ?? "?"}`),
      el("td", { class: "num" }, fmt(s.n_fr_rpm, "rpm")), el("td", { class: "num" }, fmt(s.n_t_rpm, "rpm")),
      el("td", { class: "num" }, fmt(s.torque_knm, "kN·m")), el("td", { class: "num" }, fmt(s.power_kw, "kW")),
      el("td", { class: s.overruns ? "warn" : "" }, `${s.overruns ?? "—"} misses`),
      el("td", {}, s.controller === "external" ? (s.waiting_for_controller ? "not seen" : "seen") : "internal"),
      el("td", { class: b.alarms ? "warn" : "" }, String(b.alarms))));
  }
}

const PAGES = {
  hall(main) {
    main.append(el("h1", {}, "Test hall"),
      el("table", { class: "grid", id: "hall" },
        el("thead", {}, el("tr", {}, ...["id", "bench", "state", "governor / loading", "n_FR", "n_T", "torque", "power", "timing", "controller", "alarms"].map((h) => el("th", {}, h)))),
        el("tbody", { id: "hall-body" })));
    renderHallTable();
  },

  async mnemonic(main, r) {
    await showMnemonic(main, r.bench);
  },

  async trends(main, r) {
    const channels = (state.bench.channels || []).filter((c) => c.index !== null);
    const spanS = Number(r.params.span) || 60;
    const groups = (r.params.c || "").split(";").filter(Boolean).map((g) => g.split(","));
    const bar = el("div", { class: "toolbar" });
    const search = el("input", { id: "channel-search", placeholder: "search name, group or unit" });
    const list = el("div", { id: "channel-pick", class: "pick" });
    const span = el("select", { id: "span" }, ...SPANS_S.map((s) => el("option", { value: s }, s < 60 ? `${s} s` : `${s / 60} min`)));
    span.value = String(spanS);
    span.onchange = () => setTrendParams(groups, Number(span.value));
    // paused, a chart keeps the window it showed (a hover or redraw does not move it on);
    // resumed, it follows the newest data again
    const showPaused = () => { pause.textContent = state.charts.some((c) => c.paused) ? "Resume" : "Pause"; };
    const pause = el("button", { id: "pause", onclick: () => {
      const paused = !state.charts.some((c) => c.paused);
      for (const c of state.charts) { c.zoom = paused ? (c.zoom || c.range()) : null; c.paused = paused; c.dirty = true; }
      showPaused();
    } }, "Pause");
    bar.append(search, span, pause, el("button", { onclick: () => setTrendParams([...groups, []], spanS) }, "New chart"));
    const fill = () => {
      const q = search.value.toLowerCase();
      list.replaceChildren(...channels.filter((c) => !q || `${c.name} ${c.group} ${c.unit} ${c.description}`.toLowerCase().includes(q)).slice(0, 60)
        .map((c) => el("button", { class: "chip", "data-channel": c.name, onclick: () => {
          const g = groups.length ? groups : [[]];
          if (g.flat().length < MAX_TRENDS * 2 && !g[g.length - 1].includes(c.name)) g[g.length - 1].push(c.name);
          setTrendParams(g, spanS);
        } }, `${c.name} [${c.unit}]`)));
    };
    search.oninput = fill;
    fill();
    main.append(bar, list);
    if (r.params.m) await showMnemonic(main, r.bench);  // an overview: the diagram above the trends
    const charts = el("div", { class: "charts" });
    main.append(charts);
    const byName = Object.fromEntries(channels.map((c) => [c.name, c]));
    for (const g of groups.slice(0, MAX_TRENDS)) {
      const members = g.map((n) => byName[n]).filter(Boolean);
      if (!members.length) continue;
      const canvas = el("canvas", { class: "trend", "data-channels": members.map((c) => c.name).join(",") });
      const box = el("div", { class: "chart" }, el("div", { class: "legend" }, ...members.map((c, k) => el("span", { style: `color:${COLOURS[k % COLOURS.length]}` }, `${c.name} [${c.unit}] `))), canvas);
      charts.append(box);
      const chart = new TrendChart(canvas, members, spanS);
      chart.onDraw = noteLatency;
      // the wheel zooms (and pauses) one chart; a double click resets it to the live window
      canvas.addEventListener("wheel", showPaused, { passive: true });
      canvas.addEventListener("dblclick", () => { chart.zoom = null; chart.paused = false; chart.dirty = true; showPaused(); });
      state.charts.push(chart);
      const q = new URLSearchParams({ channels: members.map((c) => c.name).join(","), span_s: spanS, points: 1500 });
      fetch(`/api/benches/${encodeURIComponent(r.bench)}/history?${q}`).then((x) => x.json()).then((h) => chart.load(h.t, h.v));
    }
    const rcp = (state.bench.channels || []).filter((c) => c.group === "rcp");
    if (rcp.length) {
      const pick = el("select", { id: "spectrum-channel" }, el("option", { value: "" }, "spectrum: off"), ...rcp.map((c) => el("option", { value: c.name }, `${c.name} [${c.unit}]`)));
      const canvas = el("canvas", { class: "spectrum", id: "spectrum" });
      pick.onchange = () => {
        state.spectrum = pick.value ? { channel: pick.value, chart: new SpectrumChart(canvas) } : null;
        sendWatch();
      };
      main.append(el("h2", {}, "Spectrum (RCP)"), pick, canvas);
    }
  },

  channels(main) {
    const filter = el("input", { id: "channel-filter", placeholder: "filter" });
    const table = el("table", { class: "grid", id: "channels" });
    const head = ["name", "group", "value", "unit", "low", "high", "status", "rate Hz", "description"];
    let sortKey = "name", descending = false;
    const keyOf = (c) => {
      if (sortKey !== "value") return c[sortKey];
      return state.live && c.index !== null ? state.live.values[c.index] : null;
    };
    const compare = (a, b) => {
      const x = keyOf(a), y = keyOf(b);
      if (x === null || x === undefined || y === null || y === undefined) return (x === null || x === undefined) - (y === null || y === undefined);
      const order = typeof x === "number" && typeof y === "number" ? x - y : String(x).localeCompare(String(y), undefined, { numeric: true });
      return descending ? -order : order;
    };
    const render = () => {
      const q = filter.value.toLowerCase();
      const rows = (state.bench.channels || []).filter((c) => !q || `${c.name} ${c.group} ${c.unit} ${c.description}`.toLowerCase().includes(q));
      rows.sort(compare);
      const sortBy = (h) => {
        const key = h === "rate Hz" ? "rate_hz" : h;
        descending = key === sortKey ? !descending : false;
        sortKey = key;
        render();
      };
      const mark = (h) => ((h === "rate Hz" ? "rate_hz" : h) === sortKey ? (descending ? " ▼" : " ▲") : "");
      table.replaceChildren(el("thead", {}, el("tr", {}, ...head.map((h) => el("th", { "data-key": h === "rate Hz" ? "rate_hz" : h, onclick: () => sortBy(h) }, h + mark(h))))),
        el("tbody", {}, ...rows.map((c) => el("tr", { "data-channel": c.name },
          el("td", {}, c.name), el("td", {}, c.group), el("td", { class: "num value", "data-index": c.index ?? "" }, c.group === "rcp" ? "stream" : "—"),
          el("td", {}, c.unit), el("td", { class: "num" }, fmt(c.low)), el("td", { class: "num" }, fmt(c.high)),
          el("td", { class: "bits", "data-index": c.index ?? "" }, ""), el("td", { class: "num" }, fmt(c.rate_hz)), el("td", {}, c.description)))));
      state.channelCells = null;
      onValues();
    };
    filter.oninput = render;
    main.append(el("h1", {}, "Channels"), filter, table);
    render();
  },

  commands(main, r) {
    if (state.config.read_only) { main.append(el("p", {}, "This station is read-only.")); return; }
    const commands = Object.fromEntries((state.bench.channels || []).filter((c) => c.group === "command").map((c) => [c.name, c]));
    const modes = state.config.modes;
    const form = el("div", { class: "commands" });
    const result = el("div", { id: "command-result", class: "result" });
    const section = (title, modeName, setpoints) => {
      if (!commands[modeName]) return;
      const select = el("select", { id: modeName }, ...(modes[modeName] || []).map((m, k) => el("option", { value: k }, m)));
      const inputs = setpoints.filter((n) => commands[n]).map((n) => {
        const c = commands[n];
        return el("label", {}, `${n} [${c.unit}] (${fmt(c.low)} … ${fmt(c.high)}) `, el("input", { id: n, type: "number", step: "any" }));
      });
      const send = el("button", { id: `send-${modeName}`, onclick: () => {
        const values = { [modeName]: Number(select.value) };
        for (const input of inputs.map((l) => l.querySelector("input"))) if (input.value !== "") values[input.id] = Number(input.value);
        confirmAndSend(r.bench, "command", values);
      } }, "Send");
      form.append(el("fieldset", {}, el("legend", {}, title), select, ...inputs, send));
    };
    section("Governor", "governor_mode", ["a_diz_deg", "n_t_setpoint_rpm", "power_setpoint_kw"]);
    section("Loading system", "loading_mode", ["speed_setpoint_rpm", "torque_setpoint_knm", "load_power_setpoint_kw"]);
    const valves = ["brake_inlet_valve_cmd", "brake_outlet_valve_cmd"].filter((n) => commands[n]);
    if (valves.length) {
      const inputs = valves.map((n) => el("label", {}, `${n} [${commands[n].unit}] `, el("input", { id: n, type: "number", step: "any" })));
      form.append(el("fieldset", {}, el("legend", {}, "Brake valves (loading mode 'valves')"), ...inputs,
        el("button", { id: "send-valves", onclick: () => {
          const values = {};
          for (const input of inputs.map((l) => l.querySelector("input"))) if (input.value !== "") values[input.id] = Number(input.value);
          confirmAndSend(r.bench, "command", values);
        } }, "Send")));
    }
    const sequence = el("fieldset", {}, el("legend", {}, "Engine and program"));
    if (commands.start) sequence.append(el("button", { id: "engine-start", onclick: () => confirmAndSend(r.bench, "command", { start: 1 }, { start: 0 }) }, "Start engine"));
    if (commands.stop) sequence.append(el("button", { id: "engine-stop", onclick: () => confirmAndSend(r.bench, "command", { stop: 1 }, { stop: 0 }) }, "Stop engine"));
    const scenario = el("select", { id: "scenario" }, ...(state.config.scenarios || []).map((n) => el("option", { value: n }, n)));
    sequence.append(el("button", { id: "trip-reset", onclick: () => confirmAndSend(r.bench, "trip_reset", {}) }, "Trip reset"),
      scenario,
      el("button", { id: "scenario-start", onclick: () => confirmAndSend(r.bench, "scenario_start", {}, null, scenario.value) }, "Start scenario"),
      el("button", { id: "scenario-stop", onclick: () => confirmAndSend(r.bench, "scenario_stop", {}) }, "Stop scenario"));
    form.append(sequence);
    main.append(el("h1", {}, "Commands"), form, result);
  },

  events(main) {
    const kind = el("select", { id: "event-kind" }, el("option", { value: "" }, "all kinds"));
    const text = el("input", { id: "event-text", placeholder: "filter text" });
    const alarms = el("input", { id: "alarms-only", type: "checkbox" });
    const timeline = el("div", { id: "timeline", class: "timeline" });
    const table = el("table", { class: "grid", id: "events" });
    for (const control of [kind, text, alarms]) control.oninput = renderEvents;
    main.append(el("h1", {}, "Events and alarms"), timeline,
      el("div", { class: "toolbar" }, kind, text, el("label", {}, alarms, " alarms only")), table);
    renderEvents();
    renderTimeline();
  },

  async protocols(main) {
    const runs = await (await fetch("/api/protocols")).json();
    main.append(el("h1", {}, "Protocols"));
    if (!runs.length) { main.append(el("p", {}, "No finished runs: start the station with --results DIR (the folders that --out wrote).")); return; }
    main.append(el("table", { class: "grid", id: "protocol-list" },
      el("thead", {}, el("tr", {}, ...["run", "scenario", "verdict", "ambient", "simulated"].map((h) => el("th", {}, h)))),
      el("tbody", {}, ...runs.map((run) => el("tr", {},
        el("td", {}, el("a", { href: `#/protocol/${encodeURIComponent(run.id)}` }, run.id)), el("td", {}, run.scenario),
        el("td", { class: run.passed ? "pass" : "fail" }, run.passed ? "PASSED" : "FAILED"),
        el("td", {}, fmt(run.ambient_c, "°C")), el("td", {}, fmt(run.simulated_s, "s")))))));
  },

  async protocol(main, r) {
    const run = await (await fetch(`/api/protocols/${encodeURIComponent(r.run)}`)).json();
    const report = run.report || {}, summary = run.summary || {};
    const doc = el("article", { class: "protocol", id: "protocol" });
    doc.append(el("h1", {}, `${report.scenario || run.id}: ${report.passed ? "PASSED" : "FAILED"}`),
      el("p", {}, report.description || ""),
      el("p", {}, `Ambient ${fmt(report.ambient_c, "°C")}; ${fmt(report.simulated_s, "s")} of bench time.`));
    if (report.aborted) doc.append(el("p", { class: "fail" }, `Not finished: ${report.aborted}`));
    doc.append(el("h2", {}, "Verdicts"), table(["step", "assertion", "verdict", "detail"],
      (report.assertions || []).map((a) => [a.step, a.name, a.passed ? "pass" : "FAIL", a.message])));
    const modes = (summary.modes || []).filter((m) => m.checked);
    if (modes.length) {
      doc.append(el("h2", {}, "Table 2 summary"), table(["mode", "quantity", "mean", "min", "max", "band", "inside"],
        modes.flatMap((m) => Object.entries(m).filter(([, s]) => s && typeof s === "object" && "mean" in s)
          .map(([q, s]) => [m.name, q, fmt(s.mean), fmt(s.min), fmt(s.max), s.band ? s.band.join(" … ") : "", s.inside === undefined ? "" : (s.inside ? "yes" : "NO")]))));
    }
    if (run.plot) doc.append(el("h2", {}, "Graphs"), el("img", { src: `/api/protocols/${encodeURIComponent(r.run)}/plot.png`, alt: "run plot", class: "plot" }));
    if (run.compare) {
      const theil = table(["channel", "unit", "Theil U %", "deviation U %", "RMSE", "samples"],
        (run.compare.channels || []).map((c) => [c.channel, c.unit, fmt(c.theil_u_pct), fmt(c.deviation_theil_u_pct), fmt(c.rmse, c.unit), c.n_samples ?? ""]));
      theil.id = "theil";
      doc.append(el("h2", {}, "Adequacy (Theil)"), theil);
    }
    main.append(el("button", { class: "noprint", onclick: () => window.print() }, "Print"), doc);
  },
};

// the bench's diagram (an SVG from the station's own server) into ``parent``
async function showMnemonic(parent, benchId) {
  const holder = el("div", { id: "mnemonic", class: "mnemonic" }, "loading the diagram…");
  parent.append(holder);
  for (let attempt = 0; attempt < 20; attempt++) {
    const response = await fetch(`/api/benches/${encodeURIComponent(benchId)}/mnemonic.svg`);
    if (response.ok) { holder.innerHTML = await response.text(); onValues(); return; }
    await new Promise((done) => setTimeout(done, 500));
  }
  holder.textContent = "the bench's profile did not arrive";
}

function table(head, rows) {
  return el("table", { class: "grid" }, el("thead", {}, el("tr", {}, ...head.map((h) => el("th", {}, h)))),
    el("tbody", {}, ...rows.map((row) => el("tr", {}, ...row.map((cell) => el("td", { class: cell === "FAIL" || cell === "NO" ? "fail" : "" }, cell ?? ""))))));
}

function setTrendParams(groups, spanS) {
  const c = groups.map((g) => g.join(",")).join(";");
  location.hash = `#/bench/${state.route.bench}/trends?c=${c}&span=${spanS}`;
}

// -- live values into the page --

// the limits a diagram's value carries (mnemonic.py: the protection's trips and the
// profile's alarm switches), null where the profile sets none
function limitsOf(node) {
  const read = (key) => (node.dataset[key] === undefined || node.dataset[key] === "" ? null : Number(node.dataset[key]));
  return { tripLow: read("tripLow"), tripHigh: read("tripHigh"), alarmLow: read("alarmLow"), alarmHigh: read("alarmHigh") };
}

// a value's colour classes: an NE43 fault first (the reading is not the quantity), then a
// trip limit passed, then an alarm limit; beside them, outside the sensor's range
function valueClass(v, bits, c, lim) {
  if (bits & 3) return "fault";
  if (v === null || v === undefined) return "";
  const beyond = (low, high) => (low !== null && v < low) || (high !== null && v > high);
  const out = [];
  if (beyond(lim.tripLow, lim.tripHigh)) out.push("trip");
  else if (beyond(lim.alarmLow, lim.alarmHigh)) out.push("alarm");
  if (c.high !== null && v > c.high) out.push("limit-high");
  if (c.low !== null && v < c.low) out.push("limit-low");
  return out.join(" ");
}

// the diagram's live nodes, found once per diagram: its value texts (the reading tspan
// only: the unit and the <title> tooltip stay as the server drew them), levels and actuators
function mnemonicNodes(svg) {
  const byName = Object.fromEntries(state.bench.channels.map((c) => [c.name, c]));
  return [...svg.querySelectorAll("[data-channel]")]
    .map((node) => ({ node, c: byName[node.dataset.channel], shown: null, text: null, cls: "",
      reading: node.querySelector("tspan.reading"), limits: limitsOf(node) }))
    .filter((entry) => entry.c && entry.c.index !== null);
}

function setClasses(entry, cls) {
  if (entry.cls === cls) return;
  if (entry.cls) entry.node.classList.remove(...entry.cls.split(" "));
  if (cls) entry.node.classList.add(...cls.split(" "));
  entry.cls = cls;
}

function onValues() {
  const live = state.live;
  if (!live || !state.bench) return;
  const values = live.values || [], bits = live.bits || [];
  const page = state.route.page;
  const svg = $("#mnemonic svg");
  if (svg) {
    // each node is touched only when its value or status changes, and at most every
    // MNEMONIC_REFRESH_MS (re-laying out ~200 SVG texts 10x a second costs the page frames)
    if (!svg.hilgwNodes) svg.hilgwNodes = mnemonicNodes(svg);
    const nowMs = performance.now();
    const due = svg.hilgwShownMs === undefined || nowMs - svg.hilgwShownMs >= MNEMONIC_REFRESH_MS;
    if (due) svg.hilgwShownMs = nowMs;
    else if (!svg.hilgwLater) {  // the newest values are shown even if no more come
      svg.hilgwLater = setTimeout(() => { svg.hilgwLater = null; onValues(); },
        MNEMONIC_REFRESH_MS - (nowMs - svg.hilgwShownMs));
    }
    for (const entry of svg.hilgwNodes) {
      const { node, c } = entry;
      const v = values[c.index], b = bits[c.index] || 0;
      if (entry.kind === undefined) {
        entry.kind = node.dataset.fill !== undefined ? "level" : node.dataset.actuator !== undefined ? "actuator" : "reading";
      }
      // between refreshes only a reading whose limit colour changes is drawn, so a limit
      // crossed for less than the refresh period still shows (with the value that crossed it)
      const cls = entry.kind === "reading" ? valueClass(v, b, c, entry.limits) : null;
      if (!due && (cls === null || cls === (entry.cls || ""))) continue;
      const key = `${v}|${b}`;
      if (entry.shown === key) continue;
      entry.shown = key;
      if (entry.kind === "level") {  // a level: the rect grows up from its bottom
        if (node.dataset.bottom === undefined) node.dataset.bottom = Number(node.getAttribute("y")) + Number(node.getAttribute("height"));
        if (node.dataset.fullHeight === undefined) node.dataset.fullHeight = node.getAttribute("height");
        const full = Number(node.dataset.fullHeight), bottom = Number(node.dataset.bottom);
        const lo = c.low ?? 0, share = Math.min(1, Math.max(0, (v - lo) / (((c.high ?? 1) - lo) || 1)));
        node.setAttribute("height", (full * share).toFixed(1));
        node.setAttribute("y", (bottom - full * share).toFixed(1));
        continue;
      }
      if (entry.kind === "actuator") {
        const lo = c.low ?? 0, open = v > lo + 0.05 * ((c.high ?? 1) - lo);
        setClasses(entry, open ? "open" : "closed");
        continue;
      }
      const text = entry.reading ? fmt(v) : fmt(v, c.unit);
      if (entry.text !== text) { entry.text = text; setText(entry.reading || node, text); }
      setClasses(entry, cls);
    }
    const banner = svg.querySelector("#trip-banner");
    if (banner) {
      const tripped = live.state === "tripped";
      if (banner.classList.contains("hidden") === tripped) banner.classList.toggle("hidden", !tripped);
      const s = live.status || {};
      const cause = tripped ? `TRIP: ${s.trip_cause || (s.watchdog_fired ? "controller watchdog" : "protection")}` : "TRIP";
      const bannerText = svg.querySelector("#trip-banner-text");
      if (bannerText && bannerText.textContent !== cause) bannerText.textContent = cause;
    }
    const holder = $("#mnemonic"), lost = live.state === "lost";
    if (holder.classList.contains("lost") !== lost) holder.classList.toggle("lost", lost);
  }
  if (page === "channels") {
    if (!state.channelCells) {
      state.channelCells = [...document.querySelectorAll("#channels td.value")].filter((td) => td.dataset.index !== "")
        .map((td) => ({ td, k: Number(td.dataset.index), bitCell: td.parentElement.querySelector("td.bits"), text: null, bits: null }));
    }
    for (const cell of state.channelCells) {
      const text = fmt(values[cell.k]), b = bits[cell.k] || 0;
      if (cell.text !== text) { cell.text = text; cell.td.textContent = text; }
      if (cell.bits !== b) { cell.bits = b; cell.bitCell.textContent = bitsText(b); cell.bitCell.classList.toggle("warn", b !== 0); }
    }
  } else if (page === "events") {
    renderTimeline();
  }
}

// a text's one Text node changed in place: textContent would replace the node, and Blink
// then recalculates its style as well as laying it out again
function setText(node, text) {
  const child = node.firstChild;
  if (child && child.nodeType === Node.TEXT_NODE && !child.nextSibling) child.data = text;
  else node.textContent = text;
}

function onTrend(trend) {
  if (!state.charts.length) return;
  const names = trend.channels;
  for (const chart of state.charts) {
    const cols = chart.channels.map((c) => names.indexOf(c.name));
    chart.append(trend.t, trend.v.map((row) => cols.map((k) => row[k])));
  }
}

function noteLatency(newestT) {
  const live = state.live;
  if (newestT === null || !live || !live.status || live.status.wall_time_s === undefined) return;
  const offset = live.status.wall_time_s - live.status.bench_time_s;
  const stats = window.hilgwStats;
  stats.latencies_ms.push(Date.now() - (newestT + offset) * 1000);
  if (stats.latencies_ms.length > 20000) stats.latencies_ms.splice(0, 10000);
}

function frame() {
  let drew = false;
  for (const chart of state.charts) drew = chart.draw() || drew;
  if (state.spectrum && state.spectrum.chart.draw()) { drew = true; window.hilgwStats.spectra++; }
  window.hilgwStats.frames++;
  if (drew) window.hilgwStats.draws++;
  requestAnimationFrame(frame);
}

// -- events --

function onEvents(events) {
  // an event is known by what it says (the station renumbers its events when it merges
  // the ones logged before it joined); kept in bench time
  const id = (e) => `${e.time_s}|${e.kind}|${e.text}`;
  const known = new Map(state.events.map((e) => [id(e), e]));
  let late = false;
  for (const e of events) {
    const old = known.get(id(e));
    if (old) { Object.assign(old, e); continue; }
    if (state.events.length && e.time_s < state.events[state.events.length - 1].time_s) late = true;
    state.events.push(e);
  }
  if (late) state.events.sort((a, b) => a.time_s - b.time_s);
  if (state.events.length > 2000) state.events.splice(0, state.events.length - 2000);
  if (state.route.page === "events") { renderEvents(); renderTimeline(); }
}

function renderEvents() {
  const table = $("#events");
  if (!table) return;
  const kindSelect = $("#event-kind");
  const kinds = [...new Set(state.events.map((e) => e.kind))].sort();
  if (kindSelect.options.length !== kinds.length + 1) {
    const chosen = kindSelect.value;
    kindSelect.replaceChildren(el("option", { value: "" }, "all kinds"), ...kinds.map((k) => el("option", { value: k }, k)));
    kindSelect.value = chosen;
  }
  const kind = kindSelect.value, q = $("#event-text").value.toLowerCase(), alarmsOnly = $("#alarms-only").checked;
  const rows = state.events.filter((e) => (!kind || e.kind === kind) && (!q || e.text.toLowerCase().includes(q)) && (!alarmsOnly || e.alarm)).slice(-500).reverse();
  table.replaceChildren(el("thead", {}, el("tr", {}, ...["time s", "kind", "event", "ack"].map((h) => el("th", {}, h)))),
    el("tbody", {}, ...rows.map((e) => el("tr", { class: e.alarm ? (e.ack ? "alarm acked" : "alarm") : "", "data-kind": e.kind },
      el("td", { class: "num" }, e.time_s.toFixed(3)), el("td", {}, e.kind), el("td", {}, e.text),
      el("td", {}, e.alarm ? (e.ack ? `by ${e.ack}` : el("button", { class: "ack", onclick: () => acknowledge(e) }, "Acknowledge")) : "")))));
}

async function acknowledge(event) {
  const operator = operatorName();
  if (!operator) { alertOperator(); return; }
  const response = await fetch(`/api/benches/${encodeURIComponent(state.route.bench)}/ack`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ seq: event.seq, operator }),
  });
  if (response.ok && (await response.json()).ok) { event.ack = operator; renderEvents(); }
}

function renderTimeline() {
  const box = $("#timeline");
  if (!box || !state.live) return;
  const s = state.live.status || {};
  const verdicts = state.events.filter((e) => e.kind === "assertion");
  const steps = s.program_steps || 0, step = s.program_step || 0;
  const key = [s.program, step, steps, s.program_step_name, s.program_done, s.manual_operator, verdicts.length].join("|");
  if (box.dataset.shown === key) return;
  box.dataset.shown = key;
  box.replaceChildren(
    el("div", {}, s.program ? `Program ${s.program}: step ${step} of ${steps} — ${s.program_step_name || ""}${s.program_done ? " (done)" : ""}` : "No test program running",
      s.manual_operator ? ` · manual control by ${s.manual_operator}` : ""),
    el("progress", { max: Math.max(steps, 1), value: step }),
    el("ul", { class: "verdicts" }, ...verdicts.map((e) => el("li", { class: e.text.startsWith("PASS") ? "pass" : "fail" }, `${e.time_s.toFixed(1)} s ${e.text}`))));
}

// -- commands --

function alertOperator() {
  const input = $("#operator");
  input.classList.add("missing");
  input.focus();
  const result = $("#command-result");
  if (result) { result.textContent = "Enter your operator name first."; result.className = "result refused"; }
}

function confirmAndSend(benchId, action, values, after = null, scenario = null) {
  const operator = operatorName();
  if (!operator) { alertOperator(); return; }
  let text = action === "command" ? Object.entries(values).map(([k, v]) => `${k} = ${v}`).join(", ") : action.replace("_", " ");
  if (scenario) text += ` '${scenario}'`;
  const panel = el("div", { class: "confirm", id: "confirm" },
    el("p", {}, `Send to ${benchId} as ${operator}: ${text}?`),
    el("button", { id: "confirm-yes", onclick: async () => { panel.remove(); await send(benchId, action, values, operator, after, scenario); } }, "Confirm"),
    el("button", { id: "confirm-no", onclick: () => panel.remove() }, "Cancel"));
  const old = $("#confirm"); if (old) old.remove();
  document.body.append(panel);
}

async function send(benchId, action, values, operator, after, scenario = null) {
  const result = $("#command-result");
  if (result) { result.textContent = "sending…"; result.className = "result"; }
  const post = (v) => fetch(`/api/benches/${encodeURIComponent(benchId)}/op`, {
    method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify(scenario ? { operator, action, scenario } : { operator, action, values: v }),
  });
  let reply;
  try {
    const response = await post(values);
    reply = response.ok ? await response.json() : { accepted: false, reason: (await response.text()).trim() };
    if (reply.accepted && after) { await new Promise((done) => setTimeout(done, 300)); await post(after); }
  } catch (error) {
    reply = { accepted: false, reason: String(error) };
  }
  if (result) {
    result.textContent = reply.accepted ? `accepted: ${reply.text || ""}` : `refused: ${reply.reason}`;
    result.className = "result " + (reply.accepted ? "accepted" : "refused");
    result.classList.remove("hidden");
  }
}

// -- start --

async function start() {
  const op = $("#operator");
  op.value = localStorage.getItem("hilgw.operator") || "";
  op.oninput = () => { localStorage.setItem("hilgw.operator", op.value.trim()); op.classList.remove("missing"); };
  state.config = await (await fetch("/api/config")).json();
  document.body.classList.toggle("read-only", state.config.read_only);
  window.addEventListener("hashchange", route);
  connect();
  await route();
  requestAnimationFrame(frame);
}

start();

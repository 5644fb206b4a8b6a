// The run page's glue over Plotly: linked time plots, a shared time cursor, the mechanism
// drawn at the cursor, and (live pages) rows appended as the server pushes them.
// Every number drawn was computed in Python (ckc_fmu.analysis.view.page); nothing here
// computes physics.
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("ckc-data").textContent);
  const R = D.rows;
  const $ = (id) => document.getElementById(id);
  const CFG = {responsive: true, displaylogo: false};
  const TIME_PLOTS = ["dev", "vel", "force", "free"];
  const FONT = {size: 12};
  const state = {row: 0, follow: true, updates: 0, firstUpdate: null, lastUpdate: null, playing: false,
                 ended: false};

  const len = () => R.t.length;
  // a series the run records (a live page starts with every series empty)
  const has = (k) => Array.isArray(R[k]) && (D.live || R[k].length > 0);

  // ------------------------------------------------------------------ trace specs
  // A spec names the series (keys of R) a trace draws; the live page extends traces by spec.
  const SPECS = {
    xy: [
      {x: "x", y: "y", name: "gripper path", line: {color: "#d62728", width: 1.4}},
      {x: "xd", y: "yd", name: "set-point", line: {color: "#1f77b4", width: 1, dash: "dot"}},
    ],
    dev: [
      {x: "t", y: "dev", name: "distance to the desired curve", line: {color: "#d62728", width: 1.3}},
      {x: "t", y: "err", name: "distance to the set-point", line: {color: "#1f77b4", width: 1, dash: "dash"}},
    ],
    vel: [
      {x: "t", y: "vxd", name: "desired vx", line: {color: "#666", width: 1.6}, yaxis: "y"},
      {x: "t", y: "vx", name: "actual vx", line: {color: "#d62728", width: 1}, yaxis: "y"},
      {x: "t", y: "vyd", name: "desired vy", line: {color: "#666", width: 1.6, dash: "dot"}, yaxis: "y2"},
      {x: "t", y: "vy", name: "actual vy", line: {color: "#9467bd", width: 1}, yaxis: "y2"},
    ],
    force: [
      {x: "t", y: "F1", name: "F1", line: {color: "#2ca02c", width: 1.1}},
      {x: "t", y: "F2", name: "F2", line: {color: "#ff7f0e", width: 1.1}},
    ],
  };
  const live = {};   // plot id -> the specs drawn (those whose series exist)

  function trace(s) {
    return {x: R[s.x].slice(), y: R[s.y].slice(), name: s.name, mode: "lines", type: "scatter",
            line: s.line, yaxis: s.yaxis, hovertemplate: "%{y:.4g}<extra>" + s.name + "</extra>"};
  }

  function windowShape() {
    if (!D.window) return [];
    return [{type: "rect", xref: "x", yref: "paper", x0: D.window[0], x1: D.window[1], y0: 0, y1: 1,
             fillcolor: "rgba(120,144,156,0.10)", line: {width: 0}, layer: "below"}];
  }

  function cursorShape(t) {
    return {type: "line", xref: "x", yref: "paper", x0: t, x1: t, y0: 0, y1: 1,
            line: {color: "#263238", width: 1.2, dash: "dot"}};
  }

  // [lo, hi] of series ``keys`` over the tracking window, padded: the millimetres of tracking,
  // not the approach transient, set the first view (a double click shows everything)
  function windowRange(keys, fromZero) {
    if (!D.window || !len()) return null;
    let lo = Infinity, hi = -Infinity;
    for (const k of keys) {
      if (!has(k)) continue;
      for (let i = 0; i < len(); i++) {
        const t = R.t[i], v = R[k][i];
        if (t < D.window[0] || t > D.window[1] || v == null) continue;
        if (v < lo) lo = v;
        if (v > hi) hi = v;
      }
    }
    if (!(hi >= lo)) return null;
    const pad = 0.2 * Math.max(hi - lo, 1e-3);
    return [fromZero ? 0 : lo - pad, hi + pad];
  }

  function baseLayout(title, ytitle) {
    return {title: {text: title, font: {size: 14}}, font: FONT, margin: {l: 60, r: 15, t: 40, b: 80},
            xaxis: {title: {text: "time [s]"}}, yaxis: {title: {text: ytitle}},
            legend: {orientation: "h", y: -0.32}, shapes: windowShape(), hovermode: "x unified"};
  }

  // ------------------------------------------------------------------ the plots
  function drawTimePlot(id, title, ytitle, extra) {
    const specs = SPECS[id].filter((s) => has(s.x) && has(s.y));
    live[id] = specs;
    const layout = Object.assign(baseLayout(title, ytitle), extra || {});
    layout.legend = {orientation: "h", y: id === "vel" ? -0.2 : -0.32};
    return Plotly.newPlot(id, specs.map(trace), layout, CFG);
  }

  function drawXY() {
    const specs = SPECS.xy.filter((s) => has(s.x) && has(s.y));
    live.xy = specs;
    const curve = {x: D.curve[0], y: D.curve[1], name: "desired curve", mode: "lines",
                   line: {color: "#9e9e9e", width: 2.5}, hoverinfo: "skip"};
    const marks = {x: [], y: [], name: "at the cursor", mode: "markers", type: "scatter",
                   marker: {size: [9, 8], color: ["#d62728", "#1f77b4"], symbol: ["circle", "square"]},
                   hoverinfo: "skip"};
    const layout = {title: {text: "gripper in the x-y plane (zoom in: millimetres show)", font: {size: 14}},
                    font: FONT, margin: {l: 60, r: 15, t: 40, b: 45},
                    xaxis: {title: {text: "x [mm]"}}, yaxis: {title: {text: "y [mm]"}, scaleanchor: "x"},
                    legend: {orientation: "h", y: -0.18}};
    // the desired curve first: beneath the gripper path
    return Plotly.newPlot("xy", [curve].concat(specs.map(trace), [marks]), layout, CFG);
  }

  function mechTraces(i) {
    const p = D.pivots, g = R.grip[i] || [null, null], b = R.bodies[i] || [[null, null], [null, null]];
    const xd = has("xd") ? R.xd[i] : null, yd = has("yd") ? R.yd[i] : null;
    const span = Math.max(60, p[1][0] - p[0][0]);
    return [
      {x: [p[0][0] - 0.25 * span, p[1][0] + 0.25 * span], y: [0, 0], name: "platform", mode: "lines",
       line: {color: "#37474f", width: 5}, hoverinfo: "skip"},
      {x: D.curve[0], y: D.curve[1], name: "desired curve", mode: "lines", line: {color: "#9e9e9e", width: 1.5},
       hoverinfo: "skip"},
      {x: R.x.slice(Math.max(0, i + 1 - TRAIL), i + 1), y: R.y.slice(Math.max(0, i + 1 - TRAIL), i + 1),
       name: "travelled", mode: "lines",
       line: {color: "#ef9a9a", width: 1}, hoverinfo: "skip"},
      {x: [p[0][0], b[0][0]], y: [p[0][1], b[0][1]], name: "actuator 1 body", mode: "lines",
       line: {color: "#546e7a", width: 12}, hoverinfo: "skip"},
      {x: [p[1][0], b[1][0]], y: [p[1][1], b[1][1]], name: "actuator 2 body", mode: "lines",
       line: {color: "#546e7a", width: 12}, hoverinfo: "skip"},
      {x: [p[0][0], g[0]], y: [p[0][1], g[1]], name: "link 1 (l1)", mode: "lines+markers",
       line: {color: "#1565c0", width: 3}, marker: {size: [10, 1]}, hoverinfo: "skip"},
      {x: [p[1][0], g[0]], y: [p[1][1], g[1]], name: "link 2 (l2)", mode: "lines+markers",
       line: {color: "#2e7d32", width: 3}, marker: {size: [10, 1]}, hoverinfo: "skip"},
      {x: [xd], y: [yd], name: "set-point", mode: "markers", marker: {size: 8, color: "#1f77b4", symbol: "square"},
       hoverinfo: "skip"},
      {x: [g[0]], y: [g[1]], name: "gripper", mode: "markers", marker: {size: 11, color: "#d62728"},
       hoverinfo: "skip"},
    ];
  }
  const MOVING = [2, 3, 4, 5, 6, 7, 8];
  const TRAIL = 1500;   // rows of the travelled trace drawn behind the gripper

  function drawMech() {
    const layout = {title: {text: "the mechanism at the cursor (to scale)", font: {size: 14}}, font: FONT,
                    margin: {l: 55, r: 15, t: 40, b: 45}, showlegend: false,
                    xaxis: {title: {text: "x [mm]"}}, yaxis: {title: {text: "y [mm]"}, scaleanchor: "x"}};
    return Plotly.newPlot("mech", mechTraces(Math.max(0, len() - 1)), layout, CFG);
  }

  // the free plot: any recorded column (SI units, as in results.csv)
  function drawFree() {
    const pick = $("pick");
    D.columns.forEach((c, k) => {
      const o = document.createElement("option");
      o.value = String(k);
      o.textContent = c;
      pick.appendChild(o);
    });
    const first = D.columns.indexOf(D.gripper_names[1]);
    if (first >= 0) pick.options[first].selected = true;
    const draw = () => {
      const ks = Array.from(pick.selectedOptions).map((o) => Number(o.value));
      live.freeCols = ks;
      const tr = ks.map((k) => ({x: R.t.slice(), y: D.values[k].slice(), name: D.columns[k], mode: "lines",
                                 line: {width: 1.1}}));
      const layout = baseLayout("recorded variables [SI units]", "");
      layout.shapes = windowShape().concat([cursorShape(R.t[state.row] || 0)]);
      return Plotly.react("free", tr, layout, CFG);
    };
    pick.addEventListener("change", () => draw().then(() => linkAxes()));
    return draw();
  }

  // ------------------------------------------------------------------ cursor
  function readout(i) {
    const f = (k, d, u) => (has(k) && R[k][i] != null ? R[k][i].toFixed(d) + " " + u : "n/a");
    const l = D.columns.map((c, k) => [c, k]).filter(([c]) => /\.l[12]$/.test(c) && c.startsWith(D.roles.plant + "."));
    const ls = l.map(([c, k]) => c.split(".")[1] + " = " + (1000 * D.values[k][i]).toFixed(3) + " mm").join("  ");
    return "t = " + (R.t[i] != null ? R.t[i].toFixed(3) : "?") + " s   " + ls +
           "   deviation " + f("dev", 3, "mm") + "   F1 " + f("F1", 2, "N") + "  F2 " + f("F2", 2, "N");
  }

  let lastCursorLines = 0;
  // cheap: the time plots' cursor lines are moved at most 5 times a second while a live run
  // follows its newest row (a user's cursor moves them at once)
  function setRow(i, fromUser) {
    const n = len();
    if (n === 0) return;
    i = Math.max(0, Math.min(n - 1, Math.round(i)));
    state.row = i;
    if (fromUser) state.follow = (i === n - 1);
    $("time").max = String(n - 1);
    $("time").value = String(i);
    $("readout").textContent = readout(i);
    const tr = mechTraces(i);
    Plotly.restyle("mech", {x: MOVING.map((k) => tr[k].x), y: MOVING.map((k) => tr[k].y)}, MOVING);
    // (a restyle redraws the whole plot: the x-y plot's markers and the time plots' cursor
    // lines follow a live run at most 5 times a second)
    const now = performance.now();
    if (!fromUser && D.live && now - lastCursorLines < 200) return;
    lastCursorLines = now;
    const xyMarks = document.getElementById("xy").data.length - 1;
    Plotly.restyle("xy", {x: [[R.x[i], has("xd") ? R.xd[i] : null]], y: [[R.y[i], has("yd") ? R.yd[i] : null]]},
                   [xyMarks]);
    const t = R.t[i];
    for (const id of TIME_PLOTS) {
      const gd = document.getElementById(id);
      if (!gd || !gd.layout) continue;
      Plotly.relayout(gd, {shapes: windowShape().concat([cursorShape(t)])});
    }
  }

  function setTime(t) {
    // the latest row at or before t (rows are in time order)
    let lo = 0, hi = len() - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (R.t[mid] <= t + 1e-12) lo = mid; else hi = mid - 1;
    }
    setRow(lo, true);
  }

  // linked zoom of the time axes
  let linking = false;
  function linkAxes() {
    for (const id of TIME_PLOTS) {
      const gd = document.getElementById(id);
      if (!gd || gd._ckcLinked) continue;
      gd._ckcLinked = true;
      gd.on("plotly_relayout", (ev) => {
        if (linking) return;
        let upd = null;
        if (ev["xaxis.range[0]"] !== undefined) upd = {"xaxis.range": [ev["xaxis.range[0]"], ev["xaxis.range[1]"]]};
        else if (ev["xaxis.range"]) upd = {"xaxis.range": ev["xaxis.range"]};
        else if (ev["xaxis.autorange"]) upd = {"xaxis.autorange": true};
        if (!upd) return;
        linking = true;
        Promise.all(TIME_PLOTS.filter((o) => o !== id).map((o) => Plotly.relayout(o, upd)))
          .finally(() => { linking = false; });
      });
      gd.on("plotly_click", (ev) => { if (ev.points && ev.points.length) setTime(ev.points[0].x); });
    }
  }

  function play() {
    if (state.playing) { state.playing = false; return; }
    state.playing = true;
    $("play").innerHTML = "&#10074;&#10074;";
    let w0 = performance.now(), t0 = R.t[state.row];
    if (state.row >= len() - 1) { t0 = R.t[0]; }
    const tick = () => {
      if (!state.playing) { $("play").innerHTML = "&#9654;"; return; }
      const t = t0 + (performance.now() - w0) / 1000;
      setTime(t);
      if (t >= R.t[len() - 1]) { state.playing = false; $("play").innerHTML = "&#9654;"; return; }
      setTimeout(() => requestAnimationFrame(tick), 40);
    };
    requestAnimationFrame(tick);
  }

  // ------------------------------------------------------------------ tables
  function table(el, rows, head) {
    el.innerHTML = "";
    if (head) {
      const tr = el.insertRow();
      head.forEach((h) => { const th = document.createElement("th"); th.textContent = h; tr.appendChild(th); });
    }
    rows.forEach((r) => { const tr = el.insertRow(); r.forEach((c) => { tr.insertCell().textContent = c; }); });
  }

  // ------------------------------------------------------------------ live updates
  // a live page: the mechanism and the readout follow every batch; the plots, whose redraw
  // grows with their points, are extended with what came at most every PLOT_PERIOD ms
  const PLOT_PERIOD = 200;
  let plotBacklog = [];
  let lastPlots = 0;

  function append(msg, flush) {
    const b = msg.rows;
    const n0 = len();
    for (const k of Object.keys(b)) {
      if (!Array.isArray(R[k])) R[k] = [];
      Array.prototype.push.apply(R[k], b[k]);
    }
    (msg.values || []).forEach((v, k) => { Array.prototype.push.apply(D.values[k], v); });
    plotBacklog.push(msg);
    const now = performance.now();
    if (flush || now - lastPlots >= PLOT_PERIOD) {
      lastPlots = now;
      extendPlots(merge(plotBacklog));
      plotBacklog = [];
    }
    if (state.follow || n0 === 0) setRow(len() - 1, false);
    else $("time").max = String(len() - 1);
  }

  function extendPlots(msg) {
    const b = msg.rows;
    if (!b.t || !b.t.length) return;
    const grow = (id, specs) => {
      if (!specs || !specs.length) return;
      const off = id === "xy" ? 1 : 0;
      Plotly.extendTraces(id, {x: specs.map((s) => b[s.x] || []), y: specs.map((s) => b[s.y] || [])},
                          specs.map((_, k) => k + off));
    };
    ["xy", "dev", "vel", "force"].forEach((id) => grow(id, live[id]));
    if (live.freeCols && live.freeCols.length) {
      Plotly.extendTraces("free", {x: live.freeCols.map(() => b.t), y: live.freeCols.map((k) => msg.values[k])},
                          live.freeCols.map((_, j) => j));
    }
  }

  // batches received wait here and are drawn together at the next animation frame: receiving
  // never waits for drawing, and a busy page draws less often, never falls behind
  let pending = [];
  let scheduled = false;
  function receive(msg) {
    pending.push(msg);
    if (scheduled) return;
    scheduled = true;
    requestAnimationFrame(() => {
      scheduled = false;
      const batch = merge(pending);
      pending = [];
      append(batch);
    });
  }

  function merge(msgs) {
    if (msgs.length === 0) return {rows: {}, values: []};
    if (msgs.length === 1) return msgs[0];
    const rows = {}, values = [];
    for (const m of msgs) {
      for (const k of Object.keys(m.rows)) (rows[k] = rows[k] || []).push(...m.rows[k]);
      (m.values || []).forEach((v, k) => { (values[k] = values[k] || []).push(...v); });
    }
    return {rows: rows, values: values};
  }

  function connect() {
    const token = new URLSearchParams(location.search).get("token");
    const q = token ? "?token=" + encodeURIComponent(token) : "";
    const es = new EventSource("events" + q);
    es.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      const now = performance.now();
      if (msg.rows && msg.rows.t && msg.rows.t.length) {
        state.updates += 1;
        if (state.firstUpdate === null) state.firstUpdate = now;
        state.lastUpdate = now;
        receive(msg);
      }
      if (msg.status) $("status").textContent = msg.status;
      if (msg.done) {
        state.ended = true;
        es.close();
        // the last rows: drawn everywhere (after any batch still waiting for its frame)
        requestAnimationFrame(() => requestAnimationFrame(() => append({rows: {}, values: []}, true)));
        $("stop").disabled = true;
        if (msg.metrics) table($("metrics"), msg.metrics);
      }
    };
    es.onerror = () => {
      if (!state.ended) $("status").textContent = "the run's server is gone (the run ended)";
      es.close();
    };
    const stop = $("stop");
    stop.hidden = false;
    stop.addEventListener("click", () => {
      stop.disabled = true;
      $("status").textContent = "stopping…";
      // (the end of the run may come first on the event stream: then it stays said)
      fetch("stop" + q, {method: "POST"}).then((r) => r.text())
        .then((t) => { if (!state.ended) $("status").textContent = t; });
    });
  }

  // ------------------------------------------------------------------ sweep folders
  function drawSweep() {
    const S = D.sweep;
    $("sweep").hidden = false;
    table($("runs"), S.rows, S.head);
    Array.from($("runs").rows).slice(1).forEach((tr, k) => {
      const href = S.links[k];
      if (href && location.protocol !== "file:") { tr.classList.add("clickable"); tr.title = "open this run"; tr.onclick = () => { location.href = href; }; }
    });
    const p = S.plot;
    if (!p) return Promise.resolve();
    const tr = p.kind === "heatmap"
      ? [{type: "heatmap", x: p.x, y: p.y, z: p.z, colorscale: "Viridis", colorbar: {title: {text: p.zname}},
          hovertemplate: p.xname + " %{x}<br>" + p.yname + " %{y}<br>" + p.zname + " %{z:.4g}<extra></extra>"}]
      : [{type: "scatter", mode: "markers+lines", x: p.x, y: p.z, marker: {size: 8}, name: p.zname}];
    const layout = {title: {text: p.zname + " of every run", font: {size: 14}}, font: FONT,
                    margin: {l: 70, r: 15, t: 40, b: 50}, xaxis: {title: {text: p.xname}},
                    yaxis: {title: {text: p.kind === "heatmap" ? p.yname : p.zname}}};
    return Plotly.newPlot("sweepplot", tr, layout, CFG);
  }

  // ------------------------------------------------------------------ start
  $("title").textContent = D.title;
  $("source").textContent = D.source ? "robot constants and path from " + D.source : "";
  if (D.metrics) table($("metrics"), D.metrics);
  if (D.sweep && !R) {
    document.querySelector(".grid").hidden = true;
    document.querySelector(".cursor").hidden = true;
    drawSweep().then(() => { window.ckcView.ready = true; });
    window.ckcView = {ready: false};
    return;
  }
  window.ckcView = {
    ready: false, setRow: (i) => setRow(i, true), setTime: setTime, row: () => state.row,
    stats: () => ({updates: state.updates, first: state.firstUpdate, last: state.lastUpdate, rows: len()}),
  };
  Promise.all([
    drawMech(), drawXY(),
    drawTimePlot("dev", "path deviation [mm] (double-click: the approach too)", "[mm]",
                 D.live ? {} : {yaxis: {title: {text: "[mm]"}, range: windowRange(["dev", "err"], true) || undefined}}),
    drawTimePlot("vel", "velocity components [mm/s]", "vx [mm/s]",
                 {xaxis: {title: {text: "time [s]"}, anchor: "y2"},
                  yaxis: {title: {text: "vx [mm/s]"}, domain: [0.55, 1],
                          range: D.live ? undefined : windowRange(["vx", "vxd"]) || undefined},
                  yaxis2: {title: {text: "vy [mm/s]"}, domain: [0, 0.45], anchor: "x",
                           range: D.live ? undefined : windowRange(["vy", "vyd"]) || undefined}}),
    drawTimePlot("force", "actuator forces [N]", "force [N]"),
    drawFree(),
  ]).then(() => {
    linkAxes();
    $("time").addEventListener("input", (ev) => setRow(Number(ev.target.value), true));
    $("play").addEventListener("click", play);
    setRow(D.live ? len() - 1 : 0, false);
    if (D.live) connect();
    window.ckcView.ready = true;
  });
})();

// milltwind's dashboard: polls the daemon's JSON API (relative URLs) and draws it.
// api/latest every second (numbers), api/series every 2 s (charts), api/bursts and
// api/trend every 10 s or when a new burst is stored (table, trend plots).
"use strict";

(function () {
  const state = {
    latest: null, // the /api/latest answer the page shows
    series: {}, // channel -> the /api/series answer the charts show
    bursts: [],
    trend: null,
    charts: {},
    updates: 0, // /api/latest answers rendered
    seriesUpdates: 0,
    burstUpdates: 0,
    lastBurstId: null,
    errors: 0,
  };
  window.milltwin = state; // for the browser test and for curious users

  const $ = (sel) => document.querySelector(sel);

  function get(obj, path) {
    let v = obj;
    for (const k of path.split(".")) {
      if (v === null || v === undefined) return null;
      v = v[k];
    }
    return v === undefined ? null : v;
  }

  // Numbers to `digits` significant digits, no exponent for ordinary magnitudes.
  function fmt(v, digits) {
    if (v === null || v === undefined || !Number.isFinite(v)) return "–";
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e-3 && a < 1e15) {
      const decimals = Math.max(0, digits - 1 - Math.floor(Math.log10(a)));
      return v.toFixed(Math.min(decimals, 12));
    }
    return v.toPrecision(digits);
  }

  function duration(s) {
    if (s === null || s === undefined || !Number.isFinite(s)) return "–";
    const t = Math.round(s);
    const h = Math.floor(t / 3600), m = Math.floor((t % 3600) / 60), sec = t % 60;
    return h + ":" + String(m).padStart(2, "0") + ":" + String(sec).padStart(2, "0");
  }

  function renderFields(latest) {
    for (const el of document.querySelectorAll("[data-field]")) {
      const v = get(latest, el.dataset.field);
      const f = el.dataset.format || "number";
      el.dataset.value = v === null ? "null" : String(v);
      if (f === "text") el.textContent = v === null ? "–" : String(v);
      else if (f === "int") el.textContent = v === null ? "–" : String(v);
      else if (f === "duration") el.textContent = duration(v);
      else if (f === "yesno") {
        el.textContent = v === null ? "–" : v ? el.dataset.yes : el.dataset.no;
        el.classList.toggle("yes", v === true);
        el.classList.toggle("no", v === false);
      } else {
        const scale = Number(el.dataset.scale || 1);
        el.textContent = fmt(v === null ? null : v * scale, Number(el.dataset.digits || 4));
      }
    }
    const p = get(latest, "dose.progress");
    $("#dose-bar").style.width = (p === null ? 0 : Math.max(0, Math.min(1, p)) * 100) + "%";
    $("#dose-bar").classList.toggle("done", p !== null && p >= 1);
    const twinOn = latest.twin !== null;
    $("#twin-off").hidden = twinOn;
    $("#twin-on").hidden = !twinOn;
  }

  // ---- charts (uPlot) ----

  const colours = { rpm: "#1f77b4", torque_Nm: "#d62728", power_W: "#2ca02c" };

  function width(el) {
    return Math.max(280, el.parentElement.clientWidth - 8);
  }

  function bandChart(channel, unit) {
    const el = document.getElementById("chart-" + channel);
    const c = colours[channel];
    return new uPlot(
      {
        width: width(el),
        height: 180,
        series: [
          {},
          { label: "mean", stroke: c, width: 1.5, value: (u, v) => fmt(v, 5) + " " + unit },
          { label: "min", stroke: c + "55", width: 1, points: { show: false }, value: (u, v) => fmt(v, 5) },
          { label: "max", stroke: c + "55", width: 1, points: { show: false }, value: (u, v) => fmt(v, 5) },
        ],
        bands: [{ series: [3, 2], fill: c + "22" }],
        axes: [{}, { label: unit, size: 60 }],
        scales: { x: { time: true } },
        legend: { live: true },
      },
      [[], [], [], []],
      el
    );
  }

  function stdChart() {
    const el = document.getElementById("chart-std");
    return new uPlot(
      {
        width: width(el),
        height: 180,
        series: [
          {},
          { label: "speed std", stroke: colours.rpm, width: 1.5, scale: "rpm", value: (u, v) => fmt(v, 3) + " rpm" },
          { label: "torque std", stroke: colours.torque_Nm, width: 1.5, scale: "Nm", value: (u, v) => fmt(v, 3) + " N·m" },
        ],
        axes: [{}, { scale: "rpm", label: "rpm", size: 60 }, { scale: "Nm", label: "N·m", side: 1, size: 60, grid: { show: false } }],
        scales: { x: { time: true } },
      },
      [[], [], []],
      el
    );
  }

  // Tick labels with as many decimals as the tick spacing needs (milling times of
  // bursts minutes apart differ in the third decimal of an hour).
  function tickLabels(u, ticks) {
    const step = ticks.length > 1 ? Math.abs(ticks[1] - ticks[0]) : 1;
    const decimals = step > 0 ? Math.max(0, Math.min(8, -Math.floor(Math.log10(step) + 1e-9))) : 0;
    return ticks.map((v) => v.toFixed(decimals));
  }

  function trendChart(name, unit) {
    const el = document.getElementById("trend-" + name);
    return new uPlot(
      {
        width: width(el),
        height: 170,
        series: [
          { label: "milling time, h", value: (u, v) => fmt(v, 4) + " h" },
          { label: "burst", stroke: "#444", width: 0, paths: () => null, points: { show: true, size: 8, fill: "#444" },
            value: (u, v) => fmt(v, 4) + " " + unit },
          { label: "trend", stroke: "#ff7f0e", width: 2, dash: [6, 4], points: { show: false },
            value: (u, v) => fmt(v, 4) + " " + unit },
        ],
        axes: [{ label: "milling time, h", values: tickLabels }, { label: unit, size: 60 }],
        scales: { x: { time: false } },
        legend: { show: false }, // the note below the plot says what the line is
      },
      [[], [], []],
      el
    );
  }

  function makeCharts() {
    state.charts.rpm = bandChart("rpm", "rpm");
    state.charts.torque_Nm = bandChart("torque_Nm", "N·m");
    state.charts.power_W = bandChart("power_W", "W");
    state.charts.std = stdChart();
    state.charts.trend = {
      "power_W.std": trendChart("power_W.std", "W"),
      "torque_Nm.std": trendChart("torque_Nm.std", "N·m"),
      "rpm.std": trendChart("rpm.std", "rpm"),
      "power_W.mean": trendChart("power_W.mean", "W"),
    };
    window.addEventListener("resize", () => {
      for (const k of ["rpm", "torque_Nm", "power_W", "std"]) {
        const u = state.charts[k];
        u.setSize({ width: width(u.root.parentElement), height: 180 });
      }
      for (const u of Object.values(state.charts.trend)) u.setSize({ width: width(u.root.parentElement), height: 170 });
    });
  }

  // ---- polling ----

  async function fetchJson(url) {
    const r = await fetch(url, { cache: "no-store" });
    if (!r.ok) throw new Error(url + ": HTTP " + r.status);
    return r.json();
  }

  function status(text, ok) {
    const s = $("#status");
    s.textContent = text;
    s.classList.toggle("bad", !ok);
  }

  async function pollLatest() {
    try {
      const latest = await fetchJson("api/latest");
      state.latest = latest;
      renderFields(latest);
      state.updates++;
      const t = get(latest, "last_sample.t_s");
      status(t === null ? "no sample yet" : "last sample " + new Date(t * 1000).toLocaleTimeString(), true);
      const id = get(latest, "last_burst.burst_id");
      if (id !== state.lastBurstId) {
        state.lastBurstId = id;
        pollBursts();
      }
    } catch (e) {
      state.errors++;
      status("daemon not answering (" + e.message + ")", false);
    }
  }

  function windowStep() {
    const w = Number($("#window").value);
    return { since: -w, step: Math.max(1, Math.ceil(w / 600)) };
  }

  async function pollSeries() {
    const { since, step } = windowStep();
    try {
      const answers = await Promise.all(
        ["rpm", "torque_Nm", "power_W"].map((c) => fetchJson("api/series?channel=" + c + "&since=" + since + "&step_s=" + step))
      );
      for (const s of answers) {
        state.series[s.channel] = s;
        state.charts[s.channel].setData([s.t_s, s.mean, s.min, s.max]);
      }
      // The std chart has one x axis: torque's std at speed's seconds (the two
      // answers may differ by the second committed between them).
      const r = state.series.rpm, q = state.series.torque_Nm;
      const torqueStd = new Map(q.t_s.map((t, k) => [t, q.std[k]]));
      state.charts.std.setData([r.t_s, r.std, r.t_s.map((t) => (torqueStd.has(t) ? torqueStd.get(t) : null))]);
      state.seriesUpdates++;
    } catch (e) {
      state.errors++;
    }
  }

  function cell(text) {
    const td = document.createElement("td");
    td.textContent = text;
    return td;
  }

  function renderBursts(bursts) {
    const body = $("#bursts-body");
    body.replaceChildren();
    if (bursts.length === 0) {
      const tr = document.createElement("tr");
      const td = cell("no burst stored yet");
      td.colSpan = 13;
      tr.appendChild(td);
      body.appendChild(tr);
      return;
    }
    for (const b of bursts) {
      const i = b.indicators || {};
      const tr = document.createElement("tr");
      tr.dataset.burstId = String(b.burst_id);
      const vals = [
        String(b.burst_id),
        fmt(b.milling_time_h, 5),
        String(b.samples),
        String(b.gaps),
        fmt(get(i, "rpm.mean"), 5),
        fmt(get(i, "rpm.std"), 3),
        fmt(get(i, "torque_Nm.mean"), 4),
        fmt(get(i, "torque_Nm.std"), 3),
        fmt(get(i, "power_W.mean"), 4),
        fmt(get(i, "power_W.std"), 3),
        fmt(get(b, "law.slope_Nm_per_rpm"), 3),
        fmt(get(b, "law.main_period_s"), 4),
        get(b, "law.period_matches_revolution") ? "yes" : "no",
      ];
      for (const v of vals) tr.appendChild(cell(v));
      body.appendChild(tr);
    }
  }

  function renderTrend(trend) {
    for (const [name, u] of Object.entries(state.charts.trend)) {
      const t = trend.indicators[name];
      if (!t) continue;
      const order = t.milling_time_h.map((_, k) => k).sort((a, b) => t.milling_time_h[a] - t.milling_time_h[b]);
      const x = order.map((k) => t.milling_time_h[k]);
      const y = order.map((k) => t.value[k]);
      const line = t.n >= 2 && t.slope_per_h !== null ? x.map((h) => t.intercept + t.slope_per_h * h) : x.map(() => null);
      u.setData([x, y, line]);
      const note = document.getElementById("trend-note-" + name);
      if (t.n < 3) note.textContent = "points: bursts; dashed: least-squares line. " + t.n + " burst(s) with a milling time: a trend needs 3";
      else
        note.textContent =
          "points: bursts; dashed: least-squares line. " + (t.detectable ? "Trend " : "No trend detectable: ") +
          fmt(t.slope_per_h, 3) + " per h ± " + fmt(t.slope_stderr, 2) + ", p = " + fmt(t.p_value, 2);
    }
  }

  async function pollBursts() {
    try {
      const [bursts, trend] = await Promise.all([fetchJson("api/bursts"), fetchJson("api/trend")]);
      state.bursts = bursts;
      state.trend = trend;
      renderBursts(bursts);
      renderTrend(trend);
      state.burstUpdates++;
    } catch (e) {
      state.errors++;
    }
  }

  function start() {
    makeCharts();
    $("#window").addEventListener("change", pollSeries);
    pollLatest();
    pollSeries();
    pollBursts();
    setInterval(pollLatest, 1000);
    setInterval(pollSeries, 2000);
    setInterval(pollBursts, 10000);
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();

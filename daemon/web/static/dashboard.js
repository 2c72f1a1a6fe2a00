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
    latestAt: null, // performance.now() when state.latest arrived
    answering: false, // the last api/latest request was answered
    view: null, // what the banner and the stale marks show: {state, why, stale, age_s}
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

  // Time as ISO 8601 in the browser's zone: "2026-12-22 10:48:05", or the time alone.
  const pad2 = (n) => String(n).padStart(2, "0");
  function isoTime(t_s, withDate, withSeconds = true) {
    const d = new Date(t_s * 1000);
    const time = pad2(d.getHours()) + ":" + pad2(d.getMinutes()) + (withSeconds ? ":" + pad2(d.getSeconds()) : "");
    if (!withDate) return time;
    return d.getFullYear() + "-" + pad2(d.getMonth() + 1) + "-" + pad2(d.getDate()) + " " + time;
  }
  // x-axis ticks: the time, with the date on the first tick and where the day changes.
  function timeTicks(u, ticks) {
    const step = ticks.length > 1 ? ticks[1] - ticks[0] : 1;
    let day = null;
    return ticks.map((t) => {
      const full = isoTime(t, true, step < 60);
      const d = full.slice(0, 10);
      const out = d !== day ? d + "\n" + full.slice(11) : full.slice(11);
      day = d;
      return out;
    });
  }
  const timeAxis = () => ({ values: timeTicks, space: 80, size: 52 });
  const timeLegend = (u, v) => (v === null || v === undefined ? "–" : isoTime(v, true));

  function ageText(s) {
    if (s < 120) return Math.max(0, Math.round(s)) + " s";
    if (s < 7200) return Math.round(s / 60) + " min";
    return fmt(s / 3600, 3) + " h";
  }

  // The age of the last sample now, by the daemon's clock at its answer plus the time
  // since the answer came (so it keeps growing while the daemon does not answer).
  function sampleAge() {
    const l = state.latest;
    if (!l || !l.last_sample || l.now_s === undefined || state.latestAt === null) return null;
    return l.now_s - l.last_sample.t_s + (performance.now() - state.latestAt) / 1000;
  }

  // RUNNING, STOPPED, FAULT or DEGRADED, and why (docs/dashboard.md "The state banner").
  function pageState(l, age) {
    if (!state.answering) return ["FAULT", "the daemon does not answer"];
    const h = l.health || { state: "ok", reasons: [] };
    if (h.state === "unhealthy") return ["FAULT", h.reasons.join("; ")];
    if (h.state === "degraded") return ["DEGRADED", h.reasons.join("; ")];
    if (l.source_ended) return ["STOPPED", "the source has ended"];
    if (!l.last_sample) return ["STOPPED", "no sample yet"];
    if (!l.acquiring || (age !== null && age > l.stale_after_s)) return ["DEGRADED", "no sample for " + ageText(age)];
    const rpm = l.rolling ? l.rolling.rpm_mean : l.last_sample.rpm;
    if (Math.abs(rpm) < l.milling_rpm_min)
      return ["STOPPED", "the mill is not turning (" + fmt(rpm, 3) + " rpm, below " + fmt(l.milling_rpm_min, 3) + ")"];
    return ["RUNNING", fmt(l.last_sample.rpm, 4) + " rpm · " + fmt(l.last_sample.power_W, 4) + " W"];
  }

  // The banner, and every live value greyed with its age once the last sample is older
  // than stale_after_s (a few poll periods) or the daemon stopped acquiring.
  function renderState() {
    const l = state.latest;
    const age = sampleAge();
    const [st, why] = l ? pageState(l, age) : ["FAULT", "the daemon does not answer"];
    const stale = !state.answering || !l || !l.acquiring || age === null || age > l.stale_after_s;
    const banner = $("#banner");
    banner.dataset.state = st;
    $("#banner-state").textContent = st;
    $("#banner-why").textContent = why;
    const ageLabel = age === null ? "no sample" : "last sample " + ageText(age) + " ago";
    for (const card of document.querySelectorAll(".card.live")) {
      card.classList.toggle("stale", stale);
      card.querySelector(".age").textContent = stale ? ageLabel : "";
    }
    // The time left is at the current power: none while not acquiring, so it pauses.
    const eta = document.querySelector('[data-field="dose.time_left_s"]');
    const paused = stale && eta.dataset.value !== "null";
    $("#dose-eta").classList.toggle("paused", paused);
    if (paused) eta.textContent = "paused";
    $("#dose-card .age").textContent = paused ? "time left paused: not acquiring" : "";
    state.view = { state: st, why: why, stale: stale, age_s: age };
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
    $("#dose-hint").hidden = get(latest, "dose.reference_Wh_per_g") !== null;
    const twinOn = latest.twin !== null;
    $("#twin-off").hidden = twinOn;
    $("#twin-on").hidden = !twinOn;
  }

  // ---- charts (uPlot) ----

  const colours = { rpm: "#1f77b4", torque_Nm: "#d62728", power_W: "#2ca02c" };

  function width(el) {
    return Math.max(200, el.parentElement.clientWidth - 8);
  }

  // Seconds without a rollup row are a gap, drawn as one: a null one step after the
  // last row before each jump (uPlot breaks its lines at nulls), and one at the daemon's
  // `now` when the newest row is older than two steps (the source is gone now).
  function withGaps(t, cols, step, now_s) {
    const out = [[], ...cols.map(() => [])];
    const gap = (x) => {
      out[0].push(x);
      for (let j = 1; j < out.length; j++) out[j].push(null);
    };
    for (let k = 0; k < t.length; k++) {
      if (k > 0 && t[k] - t[k - 1] > 1.5 * step) gap(t[k - 1] + step);
      out[0].push(t[k]);
      for (let j = 0; j < cols.length; j++) out[j + 1].push(cols[j][k]);
    }
    if (t.length && now_s !== null && now_s - t[t.length - 1] > 2 * step + 1) gap(Math.floor(now_s));
    return out;
  }

  // A sane range for few points: one burst at 0 h gets a short span around it, not 0-100 h.
  function padRange(u, min, max) {
    if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [0, 1];
    const span = max - min;
    const pad = span > 0 ? span * 0.08 : Math.max(Math.abs(min) * 0.1, 0.05);
    return [min - pad, max + pad];
  }
  // uPlot hands the x range of a single point over as [x, x + 100]: range on the data itself.
  function padDataRange(u, min, max) {
    const xs = (u.data && u.data[0] ? u.data[0] : []).filter((v) => Number.isFinite(v));
    return xs.length ? padRange(u, Math.min(...xs), Math.max(...xs)) : padRange(u, min, max);
  }

  function bandChart(channel, unit) {
    const el = document.getElementById("chart-" + channel);
    const c = colours[channel] || "#9467bd"; // a named channel
    return new uPlot(
      {
        width: width(el),
        height: 180,
        series: [
          { value: timeLegend },
          { label: "mean", stroke: c, width: 1.5, value: (u, v) => fmt(v, 5) + " " + unit },
          { label: "min", stroke: c + "55", width: 1, points: { show: false }, value: (u, v) => fmt(v, 5) },
          { label: "max", stroke: c + "55", width: 1, points: { show: false }, value: (u, v) => fmt(v, 5) },
        ],
        bands: [{ series: [3, 2], fill: c + "22" }],
        axes: [timeAxis(), { label: unit, size: 60 }],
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
          { value: timeLegend },
          { label: "speed std", stroke: colours.rpm, width: 1.5, scale: "rpm", value: (u, v) => fmt(v, 3) + " rpm" },
          { label: "torque std", stroke: colours.torque_Nm, width: 1.5, scale: "Nm", value: (u, v) => fmt(v, 3) + " N·m" },
        ],
        axes: [timeAxis(), { scale: "rpm", label: "rpm", size: 60 }, { scale: "Nm", label: "N·m", side: 1, size: 60, grid: { show: false } }],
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
        scales: { x: { time: false, range: padDataRange }, y: { range: padRange } },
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
    state.charts.twinTrack = trendChart("twin_track", "");
    window.addEventListener("resize", () => {
      for (const k of ["rpm", "torque_Nm", "power_W", "std", ...named.map((n) => n.name)]) {
        const u = state.charts[k];
        u.setSize({ width: width(u.root.parentElement), height: 180 });
      }
      for (const u of Object.values(state.charts.trend)) u.setSize({ width: width(u.root.parentElement), height: 170 });
      const tt = state.charts.twinTrack;
      tt.setSize({ width: width(tt.root.parentElement), height: 170 });
    });
  }

  // ---- named channels ([registers.<name>]: vial_temperature_C, motor_current_A, ...) ----
  // Fixed while the daemon runs: made once, the first time api/latest lists them.

  const named = []; // [{name, unit}] in api/latest's order

  function element(tag, attrs, text) {
    const el = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) el.setAttribute(k, v);
    if (text !== undefined) el.textContent = text;
    return el;
  }

  function ensureNamed(channels) {
    if (!channels || channels.length === named.length) return;
    const cards = $("#named-cards"), charts = $("#named-charts"), trends = $("#named-trends");
    channels.forEach((c, k) => {
      if (k < named.length) return;
      named.push({ name: c.name, unit: c.unit });
      const card = element("div", { class: "card live", "data-channel": c.name });
      const h = element("h2", {}, c.name + " ");
      h.appendChild(element("small", { class: "age" }));
      card.appendChild(h);
      const big = element("div", { class: "big" });
      big.appendChild(element("span", { "data-field": "channels." + k + ".value", "data-digits": "4" }));
      big.append(" ");
      big.appendChild(element("small", {}, c.unit));
      card.appendChild(big);
      const sub = element("div", { class: "sub" }, "rolling mean ");
      sub.appendChild(element("span", { "data-field": "channels." + k + ".rolling_mean", "data-digits": "5" }));
      sub.append(" " + c.unit + ", std ");
      sub.appendChild(element("span", { "data-field": "channels." + k + ".rolling_std", "data-digits": "3" }));
      sub.append(" " + c.unit);
      card.appendChild(sub);
      cards.appendChild(card);
      const chart = element("div", { class: "chart" });
      chart.appendChild(element("h3", {}, c.name + ", " + c.unit + " — 1 s mean, min–max band"));
      chart.appendChild(element("div", { id: "chart-" + c.name }));
      charts.appendChild(chart);
      state.charts[c.name] = bandChart(c.name, c.unit);
      const trend = element("div", { class: "chart" });
      trend.appendChild(element("h3", {}, c.name + " mean, " + c.unit));
      trend.appendChild(element("div", { id: "trend-" + c.name + ".mean" }));
      trend.appendChild(element("div", { class: "note", id: "trend-note-" + c.name + ".mean" }));
      trends.appendChild(trend);
      state.charts.trend[c.name + ".mean"] = trendChart(c.name + ".mean", c.unit);
    });
    cards.hidden = charts.hidden = trends.hidden = named.length === 0;
    pollSeries();
    pollBursts();
  }

  // ---- polling ----

  async function fetchJson(url) {
    const r = await fetch(url, { cache: "no-store" });
    if (!r.ok) throw new Error(url + ": HTTP " + r.status);
    return r.json();
  }

  function status(text, ok) {
    state.answering = ok;
    const s = $("#status");
    s.textContent = text;
    s.classList.toggle("bad", !ok);
  }

  async function pollLatest() {
    try {
      const latest = await fetchJson("api/latest");
      state.latest = latest;
      state.latestAt = performance.now();
      ensureNamed(latest.channels);
      renderFields(latest);
      const t = get(latest, "last_sample.t_s");
      status(t === null ? "no sample yet" : "last sample " + isoTime(t, true), true);
      renderState();
      state.updates++;
      const id = get(latest, "last_burst.burst_id");
      if (id !== state.lastBurstId) {
        state.lastBurstId = id;
        pollBursts();
      }
    } catch (e) {
      state.errors++;
      status("daemon not answering (" + e.message + ")", false);
      renderState();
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
        ["rpm", "torque_Nm", "power_W", ...named.map((n) => n.name)].map((c) => fetchJson("api/series?channel=" + c + "&since=" + since + "&step_s=" + step))
      );
      const now = state.latest && state.latest.now_s !== undefined ? state.latest.now_s : null;
      for (const s of answers) {
        state.series[s.channel] = s;
        state.charts[s.channel].setData(withGaps(s.t_s, [s.mean, s.min, s.max], s.step_s, now));
      }
      // The std chart has one x axis: torque's std at speed's seconds (the two
      // answers may differ by the second committed between them).
      const r = state.series.rpm, q = state.series.torque_Nm;
      const torqueStd = new Map(q.t_s.map((t, k) => [t, q.std[k]]));
      const tq = r.t_s.map((t) => (torqueStd.has(t) ? torqueStd.get(t) : null));
      state.charts.std.setData(withGaps(r.t_s, [r.std, tq], r.step_s, now));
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

  // The dynamic twin: the tracked key per burst (points: identifiable fits; dashed: the
  // weighted line), a row per burst below; hidden while [twin.track] is off.
  function renderTwinTrack(tt) {
    const section = $("#twin-track");
    const was_hidden = section.hidden;
    section.hidden = !tt;
    if (!tt) return;
    if (was_hidden) {  // made while hidden: sized now that it shows
      const u = state.charts.twinTrack;
      u.setSize({ width: width(u.root.parentElement), height: 170 });
    }
    $("#twin-track-key").textContent = tt.key;
    $("#twin-track-title").textContent = tt.key + " (bounds " + fmt(tt.bounds[0], 3) + " to " + fmt(tt.bounds[1], 3) + ")";
    const keep = tt.burst_id.map((_, k) => k).filter((k) => tt.identifiable[k] && tt.milling_time_h[k] !== null);
    keep.sort((a, b) => tt.milling_time_h[a] - tt.milling_time_h[b]);
    const x = keep.map((k) => tt.milling_time_h[k]);
    const y = keep.map((k) => tt.value[k]);
    const line = tt.trend_valid ? x.map((h) => tt.intercept + tt.slope_per_h * h) : x.map(() => null);
    state.charts.twinTrack.setData([x, y, line]);
    const unidentified = tt.identifiable.filter((v) => !v).length;
    $("#trend-note-twin_track").textContent =
      "points: identifiable fits; dashed: weighted least-squares line. " +
      (tt.trend_valid ? "Trend " + fmt(tt.slope_per_h, 3) + " per h ± " + fmt(tt.slope_stderr, 2) + ", p = " + fmt(tt.p_value, 2)
                      : "No trend yet (" + tt.n + " identifiable fit(s))") +
      (unidentified ? "; " + unidentified + " burst(s) did not identify it (left out)" : "") +
      (tt.current !== null ? "; next comparison uses " + fmt(tt.current, 4) : "");
    const body = $("#twin-track-body");
    body.replaceChildren();
    if (tt.burst_id.length === 0) {
      const tr = document.createElement("tr");
      const td = cell("no fit yet");
      td.colSpan = 6;
      tr.appendChild(td);
      body.appendChild(tr);
      return;
    }
    for (let k = 0; k < tt.burst_id.length; k++) {
      const tr = document.createElement("tr");
      tr.dataset.burstId = String(tt.burst_id[k]);
      const ok = tt.identifiable[k];
      for (const v of [String(tt.burst_id[k]), fmt(tt.milling_time_h[k], 5), ok ? fmt(tt.value[k], 4) : "—",
                       ok ? fmt(tt.sigma[k], 2) : "—", fmt(tt.chi2[k], 3), ok ? "yes" : "no: " + tt.why[k]])
        tr.appendChild(cell(v));
      body.appendChild(tr);
    }
  }

  async function pollBursts() {
    try {
      const [bursts, trend] = await Promise.all([fetchJson("api/bursts"), fetchJson("api/trend")]);
      state.bursts = bursts;
      state.trend = trend;
      renderBursts(bursts);
      renderTrend(trend);
      renderTwinTrack(trend.twin_track);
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

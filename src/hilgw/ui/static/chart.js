// Canvas charts of the operator station: rolling trends and a spectrum.
// Written here (no library): a trend is a few hundred points per channel, drawn when new
// data arrived, at most once per animation frame.
"use strict";

const COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
  "#e377c2", "#17becf", "#bcbd22", "#7f7f7f", "#003f5c", "#a05195"];

class TrendChart {
  // channels: [{name, unit, low, high}]; one value axis per unit
  constructor(canvas, channels, spanS) {
    this.canvas = canvas;
    // opaque: the compositor need not blend the trend over the page (it is drawn white);
    // on this machine's software compositor that halved the page's main-thread time
    this.ctx = canvas.getContext("2d", { alpha: false });
    this.channels = channels;
    this.spanS = spanS;
    this.paused = false;
    this.t = [];
    this.v = channels.map(() => []);
    this.cursorX = null;
    this.zoom = null; // [t0, t1] while zoomed
    this.dirty = true;
    this.newestT = null;
    this.onDraw = null;
    canvas.addEventListener("mousemove", (e) => {
      const r = canvas.getBoundingClientRect();
      this.cursorX = e.clientX - r.left;
      this.dirty = true;
    });
    canvas.addEventListener("mouseleave", () => { this.cursorX = null; this.readout = null; this.dirty = true; });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      const [t0, t1] = this.range();
      const mid = (t0 + t1) / 2, half = (t1 - t0) / 2 * (e.deltaY > 0 ? 1.25 : 0.8);
      this.zoom = [mid - half, mid + half];
      this.paused = true;
      this.dirty = true;
    }, { passive: false });
    canvas.addEventListener("dblclick", () => { this.zoom = null; this.dirty = true; });
  }

  load(times, rows) {
    this.t = times.slice();
    this.v = this.channels.map((_, k) => rows.map((row) => row[k]));
    this.newestT = times.length ? times[times.length - 1] : null;
    this.dirty = true;
  }

  append(times, rows) {
    for (let i = 0; i < times.length; i++) {
      this.t.push(times[i]);
      for (let k = 0; k < this.channels.length; k++) this.v[k].push(rows[i][k]);
    }
    if (times.length) this.newestT = times[times.length - 1];
    const last = this.t.length ? this.t[this.t.length - 1] : 0;
    let drop = 0;
    while (drop < this.t.length && this.t[drop] < last - this.spanS * 1.05) drop++;
    if (drop > 0) {
      this.t.splice(0, drop);
      for (const series of this.v) series.splice(0, drop);
    }
    if (!this.paused) this.dirty = true;
  }

  range() {
    if (this.zoom) return this.zoom;
    const last = this.t.length ? this.t[this.t.length - 1] : 0;
    return [last - this.spanS, last];
  }

  // One pass per series over the visible points: each pixel column's first, min, max and
  // last value (a trace of 3,000 points on 400 px is drawn as 400 columns, spikes kept)
  // and the axis range, into typed arrays kept from frame to frame (a Map of one object
  // per column was a few thousand allocations a frame for 12 trends). A gap (null) is
  // kept as a column of its own. Called only when something changed.
  columns(k, t0, t1, width) {
    const series = this.v[k], times = this.t;
    const store = this.store(k, times.length + 1);  // at most one entry per point
    const { px, first, min, max, last } = store;
    let n = 0, lo = Infinity, hi = -Infinity, open = -2;
    const scale = width / (t1 - t0 || 1);
    for (let i = lowerBound(times, t0); i < times.length; i++) {
      const tt = times[i];
      if (tt > t1) break;
      const y = series[i];
      if (y === null || y === undefined) {  // a gap: the pen lifts here
        if (n < px.length) { px[n] = -1; n++; }
        open = -2;
        continue;
      }
      if (y < lo) lo = y;
      if (y > hi) hi = y;
      const col = Math.floor((tt - t0) * scale);
      if (col === open) {
        const j = n - 1;
        if (y < min[j]) min[j] = y;
        if (y > max[j]) max[j] = y;
        last[j] = y;
      } else if (n < px.length) {
        px[n] = col; first[n] = min[n] = max[n] = last[n] = y; n++;
        open = col;
      }
    }
    return { store, n, lo, hi };
  }

  store(k, size) {
    if (!this.stores) this.stores = [];
    let store = this.stores[k];
    if (!store || store.px.length < size) {
      store = {
        px: new Int32Array(size), first: new Float64Array(size), min: new Float64Array(size),
        max: new Float64Array(size), last: new Float64Array(size),
      };
      this.stores[k] = store;
    }
    return store;
  }

  size() { return canvasSize(this); }

  draw() {
    if (!this.dirty) return false;
    const [t0, t1] = this.range();
    const c = this.canvas, ctx = this.ctx, dpr = window.devicePixelRatio || 1;
    const { w, h } = this.size();
    this.dirty = false;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    const units = [];
    this.channels.forEach((ch, k) => {
      let axis = units.find((a) => a.unit === ch.unit);
      if (!axis) { axis = { unit: ch.unit, members: [], lo: Infinity, hi: -Infinity }; units.push(axis); }
      axis.members.push(k);
    });
    const left = 8 + 58 * units.length, right = w - 8, top = 18, bottom = h - 22;
    const x = (t) => left + (t - t0) / (t1 - t0 || 1) * (right - left);
    const width = Math.max(1, Math.round(right - left));
    const traces = this.channels.map((_, k) => this.columns(k, t0, t1, width));
    for (const axis of units) {
      for (const k of axis.members) {
        axis.lo = Math.min(axis.lo, traces[k].lo);
        axis.hi = Math.max(axis.hi, traces[k].hi);
      }
      if (!isFinite(axis.lo)) { axis.lo = 0; axis.hi = 1; }
      if (axis.hi - axis.lo < 1e-9) { axis.lo -= 1; axis.hi += 1; }
      const pad = (axis.hi - axis.lo) * 0.05;
      axis.lo -= pad; axis.hi += pad;
    }
    ctx.strokeStyle = "#ccc"; ctx.lineWidth = 1;
    ctx.strokeRect(left, top, right - left, bottom - top);
    ctx.fillStyle = "#444"; ctx.font = "11px sans-serif";
    for (let i = 0; i <= 4; i++) {
      const tt = t0 + (t1 - t0) * i / 4;
      ctx.fillText(tt.toFixed(1) + " s", x(tt) - 16, h - 6);
    }
    units.forEach((axis, a) => {
      const ax = left - 58 * a;
      ctx.fillStyle = COLOURS[axis.members[0] % COLOURS.length];
      for (let i = 0; i <= 4; i++) {
        const val = axis.lo + (axis.hi - axis.lo) * i / 4;
        ctx.fillText(formatNumber(val), ax - 56, bottom - (bottom - top) * i / 4 + 4);
      }
      ctx.fillText(axis.unit, ax - 56, 11);
      const ky = (bottom - top) / (axis.hi - axis.lo), y0 = bottom + axis.lo * ky;
      for (const k of axis.members) {
        ctx.strokeStyle = COLOURS[k % COLOURS.length];
        ctx.beginPath();
        const { store, n } = traces[k], { px, first, min, max, last } = store;
        let pen = false;
        for (let j = 0; j < n; j++) {
          if (px[j] < 0) { pen = false; continue; }
          const cx = left + px[j];
          if (pen) ctx.lineTo(cx, y0 - first[j] * ky); else ctx.moveTo(cx, y0 - first[j] * ky);
          if (max[j] !== min[j]) { ctx.lineTo(cx, y0 - min[j] * ky); ctx.lineTo(cx, y0 - max[j] * ky); }
          ctx.lineTo(cx, y0 - last[j] * ky);
          pen = true;
        }
        ctx.stroke();
      }
    });
    if (this.cursorX !== null && this.cursorX >= left && this.cursorX <= right && this.t.length) {
      const tc = t0 + (this.cursorX - left) / (right - left) * (t1 - t0);
      let best = Math.min(lowerBound(this.t, tc), this.t.length - 1);
      if (best > 0 && Math.abs(this.t[best - 1] - tc) <= Math.abs(this.t[best] - tc)) best--;
      ctx.strokeStyle = "#888"; ctx.beginPath();
      ctx.moveTo(this.cursorX, top); ctx.lineTo(this.cursorX, bottom); ctx.stroke();
      const lines = [`t = ${this.t[best].toFixed(2)} s`].concat(this.channels.map(
        (ch, k) => `${ch.name}: ${formatNumber(this.v[k][best])} ${ch.unit}`));
      ctx.fillStyle = "rgba(255,255,255,0.85)";
      ctx.fillRect(this.cursorX + 6, top + 4, 200, 14 * lines.length + 6);
      ctx.fillStyle = "#000";
      lines.forEach((line, i) => ctx.fillText(line, this.cursorX + 10, top + 18 + 14 * i));
      this.readout = lines;
    }
    if (this.onDraw) this.onDraw(this.newestT);
    return true;
  }
}

class SpectrumChart {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.view = null;
    this.dirty = false;
  }

  set(view) { this.view = view; this.dirty = true; }

  size() { return canvasSize(this); }

  draw() {
    if (!this.dirty || !this.view) return false;
    this.dirty = false;
    const c = this.canvas, ctx = this.ctx, dpr = window.devicePixelRatio || 1;
    const { w, h } = this.size();
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const f = this.view.frequencies_hz, a = this.view.amplitudes;
    const fmax = Math.min(f.length ? f[f.length - 1] : 1, 2000);
    const amax = Math.max(1e-12, ...a.filter((_, i) => f[i] <= fmax));
    const left = 60, right = w - 10, top = 10, bottom = h - 24;
    const x = (hz) => left + hz / fmax * (right - left);
    ctx.strokeStyle = "#ccc"; ctx.strokeRect(left, top, right - left, bottom - top);
    ctx.strokeStyle = "#1f77b4"; ctx.beginPath();
    for (let i = 0; i < f.length && f[i] <= fmax; i++) {
      const y = bottom - a[i] / amax * (bottom - top);
      if (i === 0) ctx.moveTo(x(f[i]), y); else ctx.lineTo(x(f[i]), y);
    }
    ctx.stroke();
    ctx.font = "11px sans-serif"; ctx.fillStyle = "#444";
    ctx.fillText(`${formatNumber(amax)} ${this.view.unit}`, 4, top + 10);
    for (let i = 0; i <= 4; i++) ctx.fillText(`${(fmax * i / 4).toFixed(0)} Hz`, x(fmax * i / 4) - 14, h - 6);
    let row = 0;
    for (const [name, hz] of Object.entries(this.view.orders_hz)) {
      if (hz > fmax) continue;
      ctx.strokeStyle = name.includes("n_T") ? "#d62728" : "#2ca02c";
      ctx.setLineDash([4, 3]); ctx.beginPath();
      ctx.moveTo(x(hz), top); ctx.lineTo(x(hz), bottom); ctx.stroke(); ctx.setLineDash([]);
      ctx.fillStyle = ctx.strokeStyle;
      ctx.fillText(`${name} ${hz.toFixed(1)} Hz`, x(hz) + 3, top + 12 + 12 * (row++ % 4));
    }
    return true;
  }
}

// a chart's canvas CSS size, read once and then kept by a ResizeObserver: reading
// clientWidth in draw() forced a layout of the whole page (the mnemonic's live texts had
// just changed) in every animation frame
function canvasSize(chart) {
  if (!chart.cssSize) {
    const c = chart.canvas;
    chart.cssSize = { w: c.clientWidth, h: c.clientHeight };
    if (window.ResizeObserver) {
      new ResizeObserver((entries) => {
        const box = entries[entries.length - 1].contentRect;
        chart.cssSize = { w: box.width, h: box.height };
        chart.dirty = true;
      }).observe(c);
    }
  }
  return chart.cssSize;
}

// the first index whose time is >= t (times ascending), times.length if none
function lowerBound(times, t) {
  let lo = 0, hi = times.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (times[mid] < t) lo = mid + 1; else hi = mid;
  }
  return lo;
}

function formatNumber(v) {
  if (v === null || v === undefined || !isFinite(v)) return "—";
  const a = Math.abs(v);
  if (a >= 1000) return v.toFixed(0);
  if (a >= 10) return v.toFixed(1);
  if (a >= 0.1) return v.toFixed(2);
  return v.toPrecision(2);
}

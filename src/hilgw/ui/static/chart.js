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
    this.ctx = canvas.getContext("2d");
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
    canvas.addEventListener("mouseleave", () => { this.cursorX = null; this.dirty = true; });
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
  // and the axis range. Called only when something changed.
  columns(k, t0, t1, left, right) {
    const series = this.v[k], times = this.t, width = Math.max(1, Math.round(right - left));
    const cols = new Map();
    let lo = Infinity, hi = -Infinity;
    const scale = width / (t1 - t0 || 1);
    for (let i = 0; i < times.length; i++) {
      const tt = times[i];
      if (tt < t0 || tt > t1) continue;
      const y = series[i];
      if (y === null || y === undefined) { cols.set(-1 - i, null); continue; }  // a gap
      if (y < lo) lo = y;
      if (y > hi) hi = y;
      const px = Math.floor((tt - t0) * scale);
      const col = cols.get(px);
      if (col) { if (y < col.min) col.min = y; if (y > col.max) col.max = y; col.last = y; }
      else cols.set(px, { px, first: y, min: y, max: y, last: y });
    }
    return { cols, lo, hi };
  }

  draw() {
    if (!this.dirty) return false;
    const [t0, t1] = this.range();
    const c = this.canvas, ctx = this.ctx, dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth, h = c.clientHeight;
    this.dirty = false;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const units = [];
    this.channels.forEach((ch, k) => {
      let axis = units.find((a) => a.unit === ch.unit);
      if (!axis) { axis = { unit: ch.unit, members: [], lo: Infinity, hi: -Infinity }; units.push(axis); }
      axis.members.push(k);
    });
    const left = 8 + 58 * units.length, right = w - 8, top = 18, bottom = h - 22;
    const x = (t) => left + (t - t0) / (t1 - t0 || 1) * (right - left);
    const traces = this.channels.map((_, k) => this.columns(k, t0, t1, left, right));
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
      const y = (v) => bottom - (v - axis.lo) / (axis.hi - axis.lo) * (bottom - top);
      for (const k of axis.members) {
        ctx.strokeStyle = COLOURS[k % COLOURS.length];
        ctx.beginPath();
        let pen = false;
        for (const col of traces[k].cols.values()) {
          if (col === null) { pen = false; continue; }
          const px = left + col.px;
          if (pen) ctx.lineTo(px, y(col.first)); else ctx.moveTo(px, y(col.first));
          if (col.max !== col.min) { ctx.lineTo(px, y(col.min)); ctx.lineTo(px, y(col.max)); }
          ctx.lineTo(px, y(col.last));
          pen = true;
        }
        ctx.stroke();
      }
    });
    if (this.cursorX !== null && this.cursorX >= left && this.cursorX <= right && this.t.length) {
      const tc = t0 + (this.cursorX - left) / (right - left) * (t1 - t0);
      let best = 0;
      for (let i = 0; i < this.t.length; i++) {
        if (Math.abs(this.t[i] - tc) < Math.abs(this.t[best] - tc)) best = i;
      }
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

  draw() {
    if (!this.dirty || !this.view) return false;
    this.dirty = false;
    const c = this.canvas, ctx = this.ctx, dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth, h = c.clientHeight;
    c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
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

function formatNumber(v) {
  if (v === null || v === undefined || !isFinite(v)) return "—";
  const a = Math.abs(v);
  if (a >= 1000) return v.toFixed(0);
  if (a >= 10) return v.toFixed(1);
  if (a >= 0.1) return v.toFixed(2);
  return v.toPrecision(2);
}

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

  axes() {
    const units = [];
    this.channels.forEach((c, k) => {
      let axis = units.find((a) => a.unit === c.unit);
      if (!axis) { axis = { unit: c.unit, members: [], lo: Infinity, hi: -Infinity }; units.push(axis); }
      axis.members.push(k);
    });
    const [t0, t1] = this.range();
    for (const axis of units) {
      for (const k of axis.members) {
        const series = this.v[k];
        for (let i = 0; i < this.t.length; i++) {
          if (this.t[i] < t0 || this.t[i] > t1) continue;
          const y = series[i];
          if (y === null || y === undefined) continue;
          if (y < axis.lo) axis.lo = y;
          if (y > axis.hi) axis.hi = y;
        }
      }
      if (!isFinite(axis.lo)) { axis.lo = 0; axis.hi = 1; }
      if (axis.hi - axis.lo < 1e-9) { axis.lo -= 1; axis.hi += 1; }
      const pad = (axis.hi - axis.lo) * 0.05;
      axis.lo -= pad; axis.hi += pad;
    }
    return units;
  }

  draw() {
    if (!this.dirty) return false;
    this.dirty = false;
    const c = this.canvas, ctx = this.ctx, dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth, h = c.clientHeight;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const axes = this.axes();
    const left = 8 + 58 * axes.length, right = w - 8, top = 18, bottom = h - 22;
    const [t0, t1] = this.range();
    const x = (t) => left + (t - t0) / (t1 - t0 || 1) * (right - left);
    ctx.strokeStyle = "#ccc"; ctx.lineWidth = 1;
    ctx.strokeRect(left, top, right - left, bottom - top);
    ctx.fillStyle = "#444"; ctx.font = "11px sans-serif";
    for (let i = 0; i <= 4; i++) {
      const tt = t0 + (t1 - t0) * i / 4;
      ctx.fillText(tt.toFixed(1) + " s", x(tt) - 16, h - 6);
    }
    axes.forEach((axis, a) => {
      const ax = left - 58 * a;
      const colour = COLOURS[axis.members[0] % COLOURS.length];
      ctx.fillStyle = colour;
      for (let i = 0; i <= 4; i++) {
        const val = axis.lo + (axis.hi - axis.lo) * i / 4;
        const yy = bottom - (bottom - top) * i / 4;
        ctx.fillText(formatNumber(val), ax - 56, yy + 4);
      }
      ctx.fillText(axis.unit, ax - 56, 11);
      for (const k of axis.members) {
        const series = this.v[k];
        ctx.strokeStyle = COLOURS[k % COLOURS.length];
        ctx.beginPath();
        let pen = false;
        for (let i = 0; i < this.t.length; i++) {
          const tt = this.t[i], y = series[i];
          if (tt < t0 || tt > t1 || y === null || y === undefined) { pen = false; continue; }
          const py = bottom - (y - axis.lo) / (axis.hi - axis.lo) * (bottom - top);
          if (pen) ctx.lineTo(x(tt), py); else ctx.moveTo(x(tt), py);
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

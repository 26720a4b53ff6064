// Small canvas time plots: two joints, spec bands, previous runs dashed, a growing curve.
export const COLORS = ["#1565c0", "#e65100"];
const BAND = "rgba(76, 175, 80, 0.22)";
const LIMIT = "rgba(198, 40, 40, 0.10)";

function niceTicks(lo, hi, n = 5) {
  const span = hi - lo || 1;
  const step0 = span / n, mag = Math.pow(10, Math.floor(Math.log10(step0)));
  const step = [1, 2, 5, 10].map((k) => k * mag).find((s) => s >= step0) || mag * 10;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9; v += step) out.push(v);
  return out;
}

// lower bound of the index of the first sample with t > tEnd
function upto(t, tEnd) {
  let lo = 0, hi = t.length;
  while (lo < hi) { const m = (lo + hi) >> 1; if (t[m] <= tEnd) lo = m + 1; else hi = m; }
  return lo;
}

export class Plot {
  constructor(canvas) {
    this.canvas = canvas;
    this.title = canvas.dataset.title || "";
    this.points = 0; // samples drawn in the last frame (what a test can read)
  }

  // series: [{t, y: [y1, y2], dashed, alpha, tEnd}], bands: {t, lo: [..], hi: [..]} per joint,
  // limits: [l1, l2] (±), xRange [a, b], yRange [lo, hi] or null (auto)
  draw({ series, bands = null, limits = null, xRange, yRange = null }) {
    const c = this.canvas, dpr = window.devicePixelRatio || 1;
    const W = Math.max(50, c.clientWidth), H = Math.max(50, c.clientHeight);
    if (c.width !== W * dpr || c.height !== H * dpr) { c.width = W * dpr; c.height = H * dpr; }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, W, H);
    const L = 44, R = 8, T = 18, B = 20;
    const [x0, x1] = xRange;
    let [y0, y1] = yRange || this.autoRange(series, bands, limits);
    if (y1 - y0 < 1e-9) { y0 -= 1; y1 += 1; }
    const X = (t) => L + (W - L - R) * (t - x0) / (x1 - x0 || 1);
    const Y = (v) => T + (H - T - B) * (1 - (v - y0) / (y1 - y0));
    g.font = "11px system-ui, sans-serif";
    g.fillStyle = "#37474f";
    g.fillText(this.title, L, 12);
    // axes and ticks
    g.strokeStyle = "#cfd8dc"; g.lineWidth = 1; g.fillStyle = "#607d8b";
    for (const v of niceTicks(y0, y1)) {
      g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(W - R, Y(v)); g.stroke();
      g.fillText(String(+v.toPrecision(3)), 2, Y(v) + 4);
    }
    for (const v of niceTicks(x0, x1, 6)) g.fillText(String(+v.toPrecision(3)), X(v) - 6, H - 5);
    g.save();
    g.beginPath(); g.rect(L, T, W - L - R, H - T - B); g.clip();
    // torque limits: the forbidden regions shaded, the limits dashed
    if (limits) {
      limits.forEach((l, j) => {
        if (l == null) return;
        g.fillStyle = LIMIT;
        g.fillRect(L, Y(y1), W - L - R, Y(l) - Y(y1));
        g.fillRect(L, Y(-l), W - L - R, Y(y0) - Y(-l));
        g.strokeStyle = COLORS[j]; g.setLineDash([5, 4]); g.lineWidth = 1;
        for (const v of [l, -l]) { g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(W - R, Y(v)); g.stroke(); }
        g.setLineDash([]);
      });
    }
    // convergence bands around the reference (±tol), and the reference itself
    if (bands) {
      bands.lo.forEach((lo, j) => {
        const hi = bands.hi[j], t = bands.t;
        g.fillStyle = BAND;
        g.beginPath();
        for (let i = 0; i < t.length; i++) g.lineTo(X(t[i]), Y(hi[i]));
        for (let i = t.length - 1; i >= 0; i--) g.lineTo(X(t[i]), Y(lo[i]));
        g.closePath(); g.fill();
        if (bands.mid) {
          g.strokeStyle = COLORS[j]; g.globalAlpha = 0.5; g.setLineDash([2, 3]);
          g.beginPath();
          for (let i = 0; i < t.length; i++) g.lineTo(X(t[i]), Y(bands.mid[j][i]));
          g.stroke(); g.setLineDash([]); g.globalAlpha = 1;
        }
      });
    }
    let drawn = 0;
    for (const s of series) {
      const n = s.tEnd == null ? s.t.length : upto(s.t, s.tEnd);
      s.y.forEach((y, j) => {
        if (!y) return;
        g.strokeStyle = COLORS[j]; g.lineWidth = s.dashed ? 1.2 : 1.8;
        g.globalAlpha = s.alpha ?? 1; g.setLineDash(s.dashed ? [4, 3] : []);
        g.beginPath();
        for (let i = 0; i < n; i++) {
          const v = y[i];
          if (v == null) continue;
          g.lineTo(X(s.t[i]), Y(v));
        }
        g.stroke();
        if (!s.dashed) drawn += n;
      });
      g.globalAlpha = 1; g.setLineDash([]);
    }
    g.restore();
    this.points = drawn;
  }

  autoRange(series, bands, limits) {
    let lo = Infinity, hi = -Infinity;
    const take = (v) => { if (v != null && isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; } };
    for (const s of series) for (const y of s.y) if (y) for (const v of y) take(v);
    if (bands) for (const arr of [...bands.lo, ...bands.hi]) for (const v of arr) take(v);
    if (limits) for (const l of limits) if (l != null) { take(1.15 * l); take(-1.15 * l); }
    if (!isFinite(lo)) return [-1, 1];
    const pad = 0.06 * (hi - lo || 1);
    return [lo - pad, hi + pad];
  }
}

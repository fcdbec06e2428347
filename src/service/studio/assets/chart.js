// The loss terms of a training job as they come (paper §5: data, shape, slope,
// smoothness, depth), one line each on a log scale, drawn on a canvas at the size it is
// shown (sharp labels on any screen). The y axis labels as many decades as fit without
// touching (every 2nd, 5th, … decade over a wide range); stages are marked where they start,
// a skipped one by name; a few points are drawn as dots, many thinned to the canvas's width.

export const TERMS = ["data", "shape", "slope", "smoothness", "depth"];
const COLOURS = { data: "#1f6feb", shape: "#d1242f", slope: "#9a6700", smoothness: "#1a7f37", depth: "#8250df" };
const FONT_PX = 11;
/** Vertical room a y label needs, CSS pixels (its text and a gap). */
export const LABEL_PITCH_PX = FONT_PX + 5;

export class LossChart {
  constructor(canvas, legend) {
    this.canvas = canvas;
    this.legend = legend;
    this.points = []; // { x: progress 0..1, terms: {name: value}, stage }
    this.marks = []; // { x, label }: stage starts and skipped stages
    this.labels = []; // the y labels last drawn: { text, y } (CSS pixels), for the tests
    legend.replaceChildren(
      ...TERMS.map((t) => {
        const item = document.createElement("span");
        item.className = "key";
        item.style.setProperty("--colour", COLOURS[t]);
        item.textContent = t;
        return item;
      }),
    );
  }

  clear() {
    this.points = [];
    this.marks = [];
    this.draw();
  }

  /** Adds one progress report (`progress` 0..1 of the whole job, `terms` the loss terms). */
  push(progress, terms, stage = "") {
    if (!terms) return;
    const last = this.points[this.points.length - 1];
    if (stage && stage !== "done" && (!last || last.stage !== stage)) {
      this.marks.push({ x: progress, label: stage.replace("augmentation.", "") });
    }
    this.points.push({ x: progress, terms, stage });
    this.draw();
  }

  /** Marks a point of the progress axis with `label` (a stage that was skipped). */
  mark(progress, label) {
    if (this.marks.some((m) => m.label === label)) return;
    this.marks.push({ x: progress, label });
    this.draw();
  }

  /** The points to draw: all when they fit, else one per pixel column (its last report). */
  thinned(columns) {
    if (this.points.length <= columns) return this.points;
    const out = [];
    let column = -1;
    for (const p of this.points) {
      const c = Math.floor(p.x * columns);
      if (c === column) out[out.length - 1] = p;
      else out.push(p);
      column = c;
    }
    return out;
  }

  draw() {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(200, Math.round(this.canvas.clientWidth || this.canvas.width / ratio));
    const height = Math.round((width * 200) / 480);
    if (this.canvas.width !== Math.round(width * ratio)) {
      this.canvas.width = Math.round(width * ratio);
      this.canvas.height = Math.round(height * ratio);
    }
    const ctx = this.canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, width, height);
    ctx.strokeStyle = "#d0d7de";
    ctx.lineWidth = 1;
    ctx.strokeRect(0.5, 0.5, width - 1, height - 1);
    this.labels = [];
    const logs = this.points.flatMap((p) => TERMS.map((t) => p.terms[t]).filter((v) => v > 0).map(Math.log10));
    if (!logs.length) return;
    let lo = Math.floor(Math.min(...logs));
    let hi = Math.ceil(Math.max(...logs));
    if (hi === lo) hi = lo + 1;
    const [left, right, top, bottom] = [44, 10, 18, 22];
    const plot = height - top - bottom;
    const x = (p) => left + p * (width - left - right);
    const y = (v) => top + plot - ((Math.log10(v) - lo) / (hi - lo)) * plot;
    // Label every `step`-th decade, so that labels stand LABEL_PITCH_PX apart at least.
    const perDecade = plot / (hi - lo);
    const step = [1, 2, 3, 4, 5, 10, 20].find((s) => s * perDecade >= LABEL_PITCH_PX) || hi - lo;
    ctx.font = `${FONT_PX}px system-ui, sans-serif`;
    ctx.textBaseline = "middle";
    for (let e = hi; e >= lo; e--) {
      const yy = y(10 ** e);
      ctx.strokeStyle = "#eaeef2";
      ctx.beginPath();
      ctx.moveTo(left, Math.round(yy) + 0.5);
      ctx.lineTo(width - right, Math.round(yy) + 0.5);
      ctx.stroke();
      if ((hi - e) % step !== 0) continue;
      const text = e === 0 ? "1" : `1e${e}`;
      ctx.fillStyle = "#57606a";
      ctx.textAlign = "right";
      ctx.fillText(text, left - 6, yy);
      this.labels.push({ text, y: yy });
    }
    ctx.textAlign = "left";
    ctx.textBaseline = "alphabetic";
    ctx.fillStyle = "#57606a";
    ctx.fillText("progress →", width - right - 62, height - 6);
    // Where the stages start (the first at 0 is not marked), their names above the plot.
    let labelEnd = -Infinity;
    for (const m of this.marks) {
      const xx = Math.round(x(m.x)) + 0.5;
      if (m.x > 0.001) {
        ctx.strokeStyle = "#afb8c1";
        ctx.setLineDash([3, 3]);
        ctx.beginPath();
        ctx.moveTo(xx, top);
        ctx.lineTo(xx, top + plot);
        ctx.stroke();
        ctx.setLineDash([]);
      }
      const w = ctx.measureText(m.label).width;
      if (xx + 2 > labelEnd && xx + 2 + w < width) {
        ctx.fillStyle = m.label.endsWith("skipped") ? "#9a6700" : "#57606a";
        ctx.fillText(m.label, xx + 2, top - 5);
        labelEnd = xx + 2 + w + 8;
      }
    }
    const points = this.thinned(width - left - right);
    for (const t of TERMS) {
      ctx.strokeStyle = COLOURS[t];
      ctx.fillStyle = COLOURS[t];
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      let started = false;
      for (const p of points) {
        const v = p.terms[t];
        if (!(v > 0)) continue;
        if (started) ctx.lineTo(x(p.x), y(v));
        else ctx.moveTo(x(p.x), y(v));
        started = true;
      }
      ctx.stroke();
      // Few reports (a quick run sends a handful): each one a dot, so a line of two points
      // does not pass for a measured curve.
      if (points.length <= 60) {
        for (const p of points) {
          const v = p.terms[t];
          if (!(v > 0)) continue;
          ctx.beginPath();
          ctx.arc(x(p.x), y(v), 2, 0, 2 * Math.PI);
          ctx.fill();
        }
      }
    }
    this.canvas.dataset.yLabels = JSON.stringify(this.labels);
    this.canvas.dataset.points = String(points.length);
  }
}

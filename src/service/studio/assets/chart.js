// The loss terms of a training job as they come (paper §5: data, shape, slope,
// smoothness, depth), one line each on a log scale, drawn on a canvas.

export const TERMS = ["data", "shape", "slope", "smoothness", "depth"];
const COLOURS = { data: "#1f6feb", shape: "#d1242f", slope: "#9a6700", smoothness: "#1a7f37", depth: "#8250df" };

export class LossChart {
  constructor(canvas, legend) {
    this.canvas = canvas;
    this.legend = legend;
    this.points = []; // { x: progress 0..1, terms: {name: value} }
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
    this.draw();
  }

  /** Adds one progress report (`progress` 0..1 of the whole job, `terms` the loss terms). */
  push(progress, terms) {
    if (!terms) return;
    this.points.push({ x: progress, terms });
    this.draw();
  }

  draw() {
    const ctx = this.canvas.getContext("2d");
    const { width, height } = this.canvas;
    ctx.clearRect(0, 0, width, height);
    ctx.strokeStyle = "#d0d7de";
    ctx.strokeRect(0.5, 0.5, width - 1, height - 1);
    const logs = this.points.flatMap((p) => TERMS.map((t) => p.terms[t]).filter((v) => v > 0).map(Math.log10));
    if (!logs.length) return;
    let lo = Math.floor(Math.min(...logs));
    let hi = Math.ceil(Math.max(...logs));
    if (hi === lo) hi = lo + 1;
    const pad = 24;
    const x = (p) => pad + p * (width - 2 * pad);
    const y = (v) => height - pad - ((Math.log10(v) - lo) / (hi - lo)) * (height - 2 * pad);
    ctx.fillStyle = "#57606a";
    ctx.font = "11px system-ui, sans-serif";
    for (let e = lo; e <= hi; e++) {
      ctx.fillText(`1e${e}`, 2, y(10 ** e) + 4);
    }
    ctx.fillText("progress →", width - 80, height - 6);
    for (const t of TERMS) {
      ctx.strokeStyle = COLOURS[t];
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      let started = false;
      for (const p of this.points) {
        const v = p.terms[t];
        if (!(v > 0)) continue;
        if (started) ctx.lineTo(x(p.x), y(v));
        else ctx.moveTo(x(p.x), y(v));
        started = true;
      }
      ctx.stroke();
    }
  }
}

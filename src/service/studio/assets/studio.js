// The studio: the page's controls wired to the API (api.js). Three sections: a new model
// (inputs → camera alignment → live training), the models (explore one), and a comparison.
// Every request that redraws while a control moves goes through `Latest`, so dragging sends
// one request at a time and the last position always gets drawn.

import { ApiError, json, objectUrl, readEvents, request, setToken, token } from "./api.js";
import * as cam from "./camera.js";
import { LossChart } from "./chart.js";

const $ = (id) => document.getElementById(id);
const QUICK_CONFIG = { initial: { iterations: 300 }, augmentation: { enabled: false } };
const SVG_NS = "http://www.w3.org/2000/svg";

// ---- errors next to their controls --------------------------------------------------------

function showError(id, error) {
  const el = $(id);
  if (!el) return;
  el.textContent = error ? (error instanceof ApiError || error instanceof Error ? error.message : String(error)) : "";
}

/** Runs `task`, showing its error (or clearing it) in the element `errorId`. */
async function guarded(errorId, task) {
  try {
    const result = await task();
    showError(errorId, null);
    return result;
  } catch (e) {
    if (e.name !== "AbortError") showError(errorId, e);
    return undefined;
  }
}

/** At most one call of `run(value)` in flight; a value set meanwhile runs next (the last one). */
class Latest {
  constructor(run) {
    this.run = run;
    this.pending = undefined;
    this.busy = false;
  }
  set(value) {
    this.pending = value;
    if (!this.busy) this.next();
  }
  async next() {
    while (this.pending !== undefined) {
      const value = this.pending;
      this.pending = undefined;
      this.busy = true;
      try {
        await this.run(value);
      } finally {
        this.busy = false;
      }
    }
  }
}

function setImage(img, url) {
  const old = img.dataset.objectUrl;
  img.src = url;
  img.dataset.objectUrl = url;
  img.hidden = false;
  if (old && old !== url) URL.revokeObjectURL(old);
}

function download(url, filename) {
  const a = $("download-link");
  a.href = url;
  a.download = filename;
  a.click();
}

// ---- sections -----------------------------------------------------------------------------

function showSection() {
  const name = (location.hash || "#new").slice(1);
  for (const s of document.querySelectorAll(".section")) s.hidden = s.id !== name;
  for (const t of document.querySelectorAll(".tab")) {
    t.setAttribute("aria-current", t.dataset.section === name ? "page" : "false");
  }
  if (name === "models") loadModels();
  if (name === "compare") loadCompare();
}

// ---- 1 · inputs ---------------------------------------------------------------------------

const draft = { mesh: null, sketch: null, camera: null, fitCamera: null };

/** Uploads an OBJ standing on `up` (`+y`, `+z`, …; the server keeps a mesh's first one). */
async function uploadMesh(blob, name, up = "+y") {
  const form = new FormData();
  form.append("mesh", blob, name);
  form.append("up", up);
  const view = await json("POST", "/v1/meshes", { body: form });
  const bounds = cam.objBounds(await blob.text());
  if (!bounds) throw new Error(`${name}: no vertices found`);
  const upAxis = view.up_axis || up;
  return { id: view.id, name, faces: view.faces, bounds, radius: cam.radiusOf(bounds), up: upAxis };
}

/** The training mesh's up vector (the turntable's axis), +y without a mesh. */
function meshUp() {
  return cam.upVector((draft.mesh && draft.mesh.up) || "+y");
}

/** The sketch's image size and a picture of it (JSON strokes are drawn as SVG here). */
async function readSketch(blob, name) {
  const lower = name.toLowerCase();
  if (lower.endsWith(".json") || blob.type === "application/json") {
    let data;
    try {
      data = JSON.parse(await blob.text());
    } catch (e) {
      throw new Error(`${name}: not JSON (${e.message})`);
    }
    const image = data.image;
    if (!image || !(image.width > 0) || !(image.height > 0)) {
      throw new Error(`${name}: the stroke JSON has no image size ({"image": {"width", "height"}})`);
    }
    const lines = (data.strokes || []).map((stroke) => ({ points: stroke.points || [], closed: false }));
    const url = linesUrl(image, lines, { colour: "black", widthPx: 1 });
    return { blob, name, url, size: { width: image.width, height: image.height } };
  }
  const url = URL.createObjectURL(blob);
  const img = new Image();
  img.src = url;
  try {
    await img.decode();
  } catch {
    throw new Error(`${name}: the browser cannot show this picture (is it SVG, PNG or JPEG?)`);
  }
  let size = { width: img.naturalWidth, height: img.naturalHeight };
  if (lower.endsWith(".svg") || blob.type === "image/svg+xml") {
    // An SVG's image is its viewBox (SPEC §5), which the natural size may not show.
    const doc = new DOMParser().parseFromString(await blob.text(), "image/svg+xml");
    const root = doc.documentElement;
    const box = (root.getAttribute("viewBox") || "").trim().split(/[\s,]+/).map(Number);
    if (box.length === 4 && box[2] > 0 && box[3] > 0) size = { width: box[2], height: box[3] };
    else if (parseFloat(root.getAttribute("width")) > 0) {
      size = { width: parseFloat(root.getAttribute("width")), height: parseFloat(root.getAttribute("height")) };
    }
  }
  if (!(size.width > 0 && size.height > 0)) throw new Error(`${name}: no image size`);
  return { blob, name, url, size: { width: Math.round(size.width), height: Math.round(size.height) } };
}

function inputsChanged() {
  const { mesh, sketch } = draft;
  const parts = [];
  if (mesh) parts.push(`mesh ${mesh.name} (${mesh.faces} faces)`);
  if (sketch) parts.push(`sketch ${sketch.name} (${sketch.size.width}×${sketch.size.height} px)`);
  $("inputs-status").textContent = parts.length ? `Loaded: ${parts.join(", ")}.` : "";
  if (sketch) {
    setImage($("sketch-image"), sketch.url);
    $("align-empty").hidden = true;
    const canvas = $("align-canvas");
    canvas.style.setProperty("--aspect", `${sketch.size.width} / ${sketch.size.height}`);
    canvas.style.setProperty("--aspect-number", String(sketch.size.width / sketch.size.height));
  }
  const ready = Boolean(mesh && sketch);
  $("step-camera").disabled = !ready;
  $("step-train").disabled = !ready;
  if (ready) {
    const image = { width: sketch.size.width, height: sketch.size.height };
    setCamera(draft.camera ? { ...draft.camera, image } : cam.framing(mesh.bounds, image, 40, meshUp()), { reference: true });
  }
}

async function useExample() {
  await guarded("mesh-error", async () => {
    const [obj, svg] = await Promise.all([
      fetch("/studio/example/scene.obj").then((r) => r.blob()),
      fetch("/studio/example/sketch.svg").then((r) => r.blob()),
    ]);
    draft.mesh = await uploadMesh(obj, "scene.obj");
    $("mesh-up").value = "+y"; // the example stands on +y
    draft.sketch = await readSketch(svg, "sketch.svg");
    draft.camera = null;
    inputsChanged();
  });
}

// ---- 2 · camera ---------------------------------------------------------------------------

const contoursRequests = new Latest(async (camera) => {
  if (!$("show-contours").checked) {
    $("contours-image").hidden = true;
    return;
  }
  await guarded("contours-error", async () => {
    const started = performance.now();
    const drawing = await json("POST", "/v1/contours", {
      body: { mesh_id: draft.mesh.id, camera, format: "json" },
    });
    drawOverlay(drawing);
    const ms = performance.now() - started;
    $("align-caption").textContent = `Analytic contours (orange) of the current camera over the sketch, ` +
      `${drawing.curves.length} curves in ${ms.toFixed(0)} ms.`;
  });
});

/** Polylines (`{points: [[x, y], …], closed}`) in an image's pixels as an SVG object URL. */
function linesUrl(image, lines, { colour, widthPx }) {
  const svg = document.createElementNS(SVG_NS, "svg");
  svg.setAttribute("xmlns", SVG_NS);
  svg.setAttribute("viewBox", `0 0 ${image.width} ${image.height}`);
  for (const l of lines) {
    const line = document.createElementNS(SVG_NS, l.closed ? "polygon" : "polyline");
    line.setAttribute("points", l.points.map((p) => `${Number(p[0]).toFixed(1)},${Number(p[1]).toFixed(1)}`).join(" "));
    line.setAttribute("fill", "none");
    line.setAttribute("stroke", colour);
    line.setAttribute("stroke-width", String(widthPx));
    svg.append(line);
  }
  return URL.createObjectURL(new Blob([new XMLSerializer().serializeToString(svg)], { type: "image/svg+xml" }));
}

/** The contours as an orange SVG over the sketch, in the sketch's pixels. */
function drawOverlay(drawing) {
  const { width, height } = drawing.image;
  const url = linesUrl(drawing.image, drawing.curves, { colour: "#f06000", widthPx: Math.max(1.5, (width + height) / 700) });
  setImage($("contours-image"), url);
}

function setCamera(camera, { reference = false } = {}) {
  const looked = cam.withDepthRange(cam.lookAt(camera, draft.mesh ? 2 * draft.mesh.radius : 3), draft.mesh ? draft.mesh.radius : 1);
  draft.camera = looked;
  if (reference) draft.fitCamera = looked;
  const fov = looked.projection && looked.projection.fov_y_deg;
  if (fov) {
    $("fov").value = String(fov);
    $("fov-value").textContent = `${Number(fov).toFixed(1)}°`;
  }
  const rollNow = draft.fitCamera ? cam.rollDeg(looked, draft.fitCamera) : 0;
  $("roll").value = String(rollNow);
  $("roll-value").textContent = `${rollNow.toFixed(1)}°`;
  contoursRequests.set(looked);
}

async function fitCamera() {
  const button = $("fit-camera");
  button.disabled = true;
  button.textContent = "Fitting…";
  await guarded("fit-error", async () => {
    const form = new FormData();
    form.append("mesh_id", draft.mesh.id);
    form.append("sketch", draft.sketch.blob, draft.sketch.name);
    if ($("fit-keep-fov").checked) form.append("fov_y_deg", $("fov").value);
    const fit = await json("POST", "/v1/camera-fits", { body: form });
    const choices = [{ camera: fit.camera, residual: fit.residual, label: "Best fit" }].concat(
      (fit.alternatives || []).map((a, i) => ({ camera: a.camera, residual: a.residual, label: `Alternative ${i + 1}` })),
    );
    const group = $("fit-alternatives");
    group.replaceChildren(
      ...choices.map((c, i) => {
        const b = document.createElement("button");
        b.type = "button";
        b.textContent = `${c.label} · residual ${(c.residual * 100).toFixed(2)}%`;
        b.setAttribute("aria-pressed", i === 0 ? "true" : "false");
        b.addEventListener("click", () => {
          for (const other of group.children) other.setAttribute("aria-pressed", "false");
          b.setAttribute("aria-pressed", "true");
          setCamera(c.camera, { reference: true });
        });
        return b;
      }),
    );
    setCamera(fit.camera, { reference: true });
    showFitSummary(fit);
  });
  button.disabled = false;
  button.textContent = "Fit automatically";
}

/** What a person should make of a confidence (the CLI says the same words). */
function confidenceWords(confidence) {
  if (confidence >= 0.7) return "good";
  if (confidence >= 0.4) return "doubtful";
  return "poor: the drawing may not match this mesh";
}

/** The fit's numbers where the decision is made: residual, confidence in words, the field of
 * view's interval, and the warnings (kept until the next fit, not overwritten by captions). */
function showFitSummary(fit) {
  const fov = fit.camera.projection && fit.camera.projection.fov_y_deg;
  let text = `Fitted in ${fit.seconds.toFixed(1)} s: residual ${(fit.residual * 100).toFixed(2)}% of the diagonal, ` +
    `confidence ${fit.confidence.toFixed(2)} (${confidenceWords(fit.confidence)}).`;
  if (fov) {
    text += ` Field of view ${Number(fov).toFixed(1)}°`;
    if (fit.fov_interval_deg) {
      const [lo, hi] = fit.fov_interval_deg;
      text += `; it fits as well from ${lo.toFixed(0)}° to ${hi.toFixed(0)}°.`;
    } else {
      text += " (kept).";
    }
  }
  $("fit-summary").textContent = text;
  $("fit-warnings").replaceChildren(
    ...(fit.warnings || []).map((w) => {
      const li = document.createElement("li");
      li.dataset.code = w.code;
      li.textContent = w.message;
      return li;
    }),
  );
}

function wireCameraControls() {
  const canvas = $("align-canvas");
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    if (!draft.camera || $("step-camera").disabled) return;
    drag = { x: e.clientX, y: e.clientY };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const perPx = Math.PI / canvas.clientWidth; // across the picture: half a turn
    const [dx, dy] = [e.clientX - drag.x, e.clientY - drag.y];
    drag = { x: e.clientX, y: e.clientY };
    setCamera(cam.orbit(draft.camera, -dx * perPx, -dy * perPx, meshUp()));
  });
  const end = () => {
    drag = null;
  };
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);
  canvas.addEventListener("wheel", (e) => {
    if (!draft.camera || $("step-camera").disabled) return;
    e.preventDefault();
    setCamera(cam.zoom(draft.camera, Math.pow(1.1, Math.sign(e.deltaY))));
  }, { passive: false });
  canvas.addEventListener("keydown", (e) => {
    if (!draft.camera || $("step-camera").disabled) return;
    const step = (2 * Math.PI) / 180;
    const moves = {
      ArrowLeft: () => cam.orbit(draft.camera, step, 0, meshUp()),
      ArrowRight: () => cam.orbit(draft.camera, -step, 0, meshUp()),
      ArrowUp: () => cam.orbit(draft.camera, 0, step, meshUp()),
      ArrowDown: () => cam.orbit(draft.camera, 0, -step, meshUp()),
      "+": () => cam.zoom(draft.camera, 1 / 1.05),
      "=": () => cam.zoom(draft.camera, 1 / 1.05),
      "-": () => cam.zoom(draft.camera, 1.05),
    };
    if (moves[e.key]) {
      e.preventDefault();
      setCamera(moves[e.key]());
    }
  });
  $("fov").addEventListener("input", () => setCamera(cam.withFov(draft.camera, Number($("fov").value))));
  $("roll").addEventListener("input", () => {
    const now = cam.rollDeg(draft.camera, draft.fitCamera);
    setCamera(cam.roll(draft.camera, ((Number($("roll").value) - now) * Math.PI) / 180));
  });
  $("show-contours").addEventListener("change", () => contoursRequests.set(draft.camera));
}

// ---- 3 · training -------------------------------------------------------------------------

let chart;
let runningJob = null;

async function train() {
  $("train").disabled = true;
  const started = await guarded("train-error", async () => {
    const form = new FormData();
    form.append("mesh_id", draft.mesh.id);
    form.append("sketch", draft.sketch.blob, draft.sketch.name);
    form.append("camera", new Blob([JSON.stringify(draft.camera)], { type: "application/json" }), "camera.json");
    if ($("train-config").value === "quick") {
      form.append("config", new Blob([JSON.stringify(QUICK_CONFIG)], { type: "application/json" }), "config.json");
    }
    return json("POST", "/v1/training-jobs", { body: form });
  });
  if (!started) {
    $("train").disabled = false;
    return;
  }
  runningJob = started.id;
  $("training").hidden = false;
  $("cancel-training").hidden = false;
  chart.clear();
  $("training-progress").value = 0;
  $("training-stage").textContent = "Queued…";
  const end = await guarded("train-error", () => followJob(started.id));
  $("cancel-training").hidden = true;
  $("train").disabled = false;
  runningJob = null;
  if (!end) return;
  if (end.status === "succeeded" && end.model_id) {
    const name = $("model-name").value.trim();
    if (name) await guarded("train-error", () => json("PATCH", `/v1/models/${end.model_id}`, { body: { name } }));
    $("training-stage").textContent = `Done in ${end.training_seconds.toFixed(1)} s: model ${end.model_id.slice(0, 8)}… `;
    const open = document.createElement("a");
    open.href = `#models`;
    open.textContent = "Explore it";
    open.id = "open-model";
    open.addEventListener("click", () => {
      pendingModel = end.model_id;
    });
    $("training-stage").append(open);
  } else {
    $("training-stage").textContent = `Training ${end.status}${end.error ? `: ${end.error}` : ""}.`;
  }
}

/** Follows the job's events (Server-Sent Events) to its end; resolves to the ended job. */
async function followJob(id) {
  const response = await request("GET", `/v1/training-jobs/${id}/events`, { accept: "text/event-stream" });
  let ended = null;
  await readEvents(response, (name, data) => {
    const event = JSON.parse(data);
    if (name === "progress") {
      $("training-progress").value = event.progress || 0;
      const iter = event.iterations ? ` · iteration ${event.iteration} of ${event.iterations}` : "";
      const loss = event.loss != null ? ` · loss ${Number(event.loss).toPrecision(3)}` : "";
      $("training-stage").textContent = `${event.status}${event.stage ? ` · ${event.stage}` : ""}${iter}${loss}`;
      chart.push(event.progress || 0, event.loss_terms);
    } else if (name === "end") {
      ended = event;
      $("training-progress").value = event.status === "succeeded" ? 1 : $("training-progress").value;
    } else if (name === "timeout") {
      throw new Error("the event stream timed out; the job goes on (see Models)");
    }
  });
  if (!ended) throw new Error("the event stream ended before the job did");
  return ended;
}

async function cancelTraining() {
  if (!runningJob) return;
  await guarded("train-error", () => request("POST", `/v1/training-jobs/${runningJob}/cancel`));
}

// ---- models -------------------------------------------------------------------------------

let models = [];
let cursor = null;
let pendingModel = null;
let selected = null;

function metricsOf(model) {
  try {
    return typeof model.metrics === "string" ? JSON.parse(model.metrics) : model.metrics || {};
  } catch {
    return {};
  }
}

function labelOf(model) {
  return model.name || `model ${model.id.slice(0, 8)}`;
}

async function loadModels(more = false) {
  await guarded("models-error", async () => {
    const page = await json("GET", `/v1/models?limit=20${more && cursor ? `&cursor=${encodeURIComponent(cursor)}` : ""}`);
    models = more ? models.concat(page.items) : page.items;
    cursor = page.next_cursor;
    $("more-models").hidden = !cursor;
    const list = $("model-list");
    list.replaceChildren(
      ...models.map((m) => {
        const li = document.createElement("li");
        const button = document.createElement("button");
        button.type = "button";
        button.className = "model";
        button.dataset.modelId = m.id;
        const img = document.createElement("img");
        img.alt = "";
        img.width = 120;
        const text = document.createElement("span");
        const ratio = metricsOf(m).alignment_ratio;
        const strong = document.createElement("strong");
        strong.textContent = labelOf(m);
        text.append(strong, document.createElement("br"),
          `${new Date(m.created_at).toLocaleString()}${ratio != null ? ` · alignment ${Number(ratio).toFixed(3)}` : ""}`);
        button.append(img, text);
        button.addEventListener("click", () => selectModel(m));
        li.append(button);
        objectUrl("GET", `/v1/models/${m.id}/render`).then((url) => setImage(img, url), () => {});
        return li;
      }),
    );
    if (!models.length) list.textContent = "No models yet: train one under New model.";
    const wanted = pendingModel && models.find((m) => m.id === pendingModel);
    pendingModel = null;
    if (wanted) selectModel(wanted);
  });
}

const explore = { meshId: null };

function viewQuery(azimuth, elevation, extra = {}) {
  const q = new URLSearchParams({ azimuth_deg: String(azimuth), elevation_deg: String(elevation), ...extra });
  return q.toString();
}

function exploreParams() {
  const layers = [...document.querySelectorAll("input[name=layer]:checked")].map((c) => c.value);
  const extra = { layers: (layers.length ? layers : ["deviated"]).join(",") };
  if (explore.meshId) {
    extra.mesh_id = explore.meshId;
    const turn = Number($("turn").value) || 0;
    if (turn) extra.turn_deg = String(turn);
  }
  return viewQuery($("azimuth").value, $("elevation").value, extra);
}

const exploreRequests = new Latest(async (query) => {
  await guarded("explore-error", async () => {
    const started = performance.now();
    const url = await objectUrl("GET", `/v1/models/${selected.id}/render?${query}`);
    setImage($("explore-image"), url);
    $("explore-caption").textContent = `azimuth ${$("azimuth").value}°, elevation ${$("elevation").value}° · ` +
      `${(performance.now() - started).toFixed(0)} ms`;
  });
});

function redrawExplore() {
  $("azimuth-value").textContent = `${$("azimuth").value}°`;
  $("elevation-value").textContent = `${$("elevation").value}°`;
  if (selected) exploreRequests.set(exploreParams());
}

function selectModel(model) {
  selected = model;
  explore.meshId = null;
  $("explore").hidden = false;
  $("explore-title").textContent = labelOf(model);
  $("model-label").value = model.name || "";
  const m = metricsOf(model);
  const parts = Object.entries(m).filter(([, v]) => typeof v === "number").map(([k, v]) => `${k} ${Number(v).toPrecision(3)}`);
  $("model-metrics").textContent = parts.join(" · ");
  for (const b of document.querySelectorAll(".model")) b.setAttribute("aria-pressed", b.dataset.modelId === model.id ? "true" : "false");
  redrawExplore();
}

async function saveLabel() {
  const name = $("model-label").value.trim();
  const updated = await guarded("label-error", () => json("PATCH", `/v1/models/${selected.id}`, { body: { name: name || null } }));
  if (updated) {
    selected = updated;
    $("explore-title").textContent = labelOf(updated);
    models = models.map((m) => (m.id === updated.id ? updated : m));
    const entry = document.querySelector(`.model[data-model-id="${updated.id}"] strong`);
    if (entry) entry.textContent = labelOf(updated);
  }
}

async function otherMesh() {
  const file = $("other-mesh").files[0];
  if (!file) return;
  await guarded("explore-error", async () => {
    const mesh = await uploadMesh(file, file.name, $("mesh-up").value);
    explore.meshId = mesh.id;
    redrawExplore();
  });
}

async function downloadAs(kind) {
  if (!selected) return;
  await guarded("explore-error", async () => {
    const base = `${labelOf(selected).replace(/[^\w.-]+/g, "_")}`;
    if (kind === "hpm") {
      download(await objectUrl("GET", `/v1/models/${selected.id}/file`), `${base}.hpm`);
    } else {
      const url = await objectUrl("GET", `/v1/models/${selected.id}/render?${exploreParams()}&format=${kind}`);
      download(url, `${base}-az${$("azimuth").value}-el${$("elevation").value}.${kind}`);
    }
  });
}

// ---- compare ------------------------------------------------------------------------------

async function loadCompare() {
  await guarded("compare-error", async () => {
    const page = await json("GET", "/v1/models?limit=100");
    for (const [id, index] of [["compare-a", 0], ["compare-b", 1]]) {
      const select = $(id);
      const keep = select.value;
      select.replaceChildren(
        ...page.items.map((m) => {
          const o = document.createElement("option");
          o.value = m.id;
          o.textContent = `${labelOf(m)} (${new Date(m.created_at).toLocaleDateString()})`;
          return o;
        }),
      );
      const fallback = page.items[Math.min(index, page.items.length - 1)];
      select.value = page.items.some((m) => m.id === keep) ? keep : fallback ? fallback.id : "";
    }
    if (!page.items.length) throw new Error("No models yet: train two under New model.");
    redrawCompare();
  });
}

const compareRequests = new Latest(async ({ a, b, query }) => {
  await guarded("compare-error", async () => {
    const [ua, ub] = await Promise.all([
      objectUrl("GET", `/v1/models/${a}/render?${query}`),
      objectUrl("GET", `/v1/models/${b}/render?${query}`),
    ]);
    setImage($("compare-image-a"), ua);
    setImage($("compare-image-b"), ub);
    for (const [side, id] of [["a", a], ["b", b]]) {
      const select = $(`compare-${side}`);
      $(`compare-caption-${side}`).textContent = select.options[select.selectedIndex]?.textContent || id;
    }
  });
});

function redrawCompare() {
  $("compare-azimuth-value").textContent = `${$("compare-azimuth").value}°`;
  $("compare-elevation-value").textContent = `${$("compare-elevation").value}°`;
  const [a, b] = [$("compare-a").value, $("compare-b").value];
  if (a && b) compareRequests.set({ a, b, query: viewQuery($("compare-azimuth").value, $("compare-elevation").value) });
}

// ---- start --------------------------------------------------------------------------------

function wire() {
  chart = new LossChart($("loss-chart"), $("loss-legend"));
  $("token").value = token();
  $("token").addEventListener("change", () => {
    setToken($("token").value.trim());
    showError("token-error", null);
    showSection();
  });
  for (const form of document.querySelectorAll("form")) form.addEventListener("submit", (e) => e.preventDefault());
  window.addEventListener("hashchange", showSection);
  $("use-example").addEventListener("click", useExample);
  const meshChosen = async () => {
    const file = $("mesh-file").files[0];
    if (!file) return;
    await guarded("mesh-error", async () => {
      draft.mesh = await uploadMesh(file, file.name, $("mesh-up").value);
      draft.camera = null;
      inputsChanged();
    });
  };
  $("mesh-file").addEventListener("change", meshChosen);
  // A mesh keeps the up axis of its first upload: another one for the same file is the
  // server's 409, shown under the field.
  $("mesh-up").addEventListener("change", meshChosen);
  $("sketch-file").addEventListener("change", async () => {
    const file = $("sketch-file").files[0];
    if (!file) return;
    await guarded("sketch-error", async () => {
      draft.sketch = await readSketch(file, file.name);
      inputsChanged();
    });
  });
  $("fit-camera").addEventListener("click", fitCamera);
  wireCameraControls();
  $("train").addEventListener("click", train);
  $("cancel-training").addEventListener("click", cancelTraining);
  $("more-models").addEventListener("click", () => loadModels(true));
  for (const id of ["azimuth", "elevation"]) $(id).addEventListener("input", redrawExplore);
  for (const c of document.querySelectorAll("input[name=layer]")) c.addEventListener("change", redrawExplore);
  $("turn").addEventListener("change", redrawExplore);
  $("other-mesh").addEventListener("change", otherMesh);
  $("training-mesh").addEventListener("click", () => {
    explore.meshId = null;
    $("other-mesh").value = "";
    redrawExplore();
  });
  $("save-label").addEventListener("click", saveLabel);
  $("download-svg").addEventListener("click", () => downloadAs("svg"));
  $("download-png").addEventListener("click", () => downloadAs("png"));
  $("download-hpm").addEventListener("click", () => downloadAs("hpm"));
  for (const id of ["compare-a", "compare-b"]) $(id).addEventListener("change", redrawCompare);
  for (const id of ["compare-azimuth", "compare-elevation"]) $(id).addEventListener("input", redrawCompare);
  showSection();
  document.body.dataset.ready = "true";
}

wire();

// The studio: the page's controls wired to the API through its JavaScript client, imported
// from the stable URL other frontends use (/client/v1/api.js). Three sections: a new model
// (inputs → camera alignment → live training), the models (explore one), and a comparison.
// Every request that redraws while a control moves goes through `Latest`, so dragging sends
// one request at a time and the last position always gets drawn.

import { ApiError, Client } from "/client/v1/api.js";
import * as cam from "./camera.js";
import { LossChart } from "./chart.js";

const $ = (id) => document.getElementById(id);

// The API token typed at the top right, kept in the tab's session storage only: the client
// reads it for every request.
const TOKEN_KEY = "hp-api-token";
const storedToken = () => sessionStorage.getItem(TOKEN_KEY) || "";

function storeToken(value) {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
}

const api = new Client({ token: storedToken });
const QUICK_CONFIG = { initial: { iterations: 300 }, augmentation: { enabled: false } };
const SVG_NS = "http://www.w3.org/2000/svg";

// ---- errors next to their controls --------------------------------------------------------

function showError(id, error) {
  const el = $(id);
  if (!el) return;
  let text = "";
  if (error instanceof ApiError && error.status === 401) text = `${error.message} (set the API token at the top right)`;
  else if (error) text = error instanceof Error ? error.message : String(error);
  el.textContent = text;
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

/** A File of `blob` named `name` (a multipart part's filename; a mesh keeps it). */
function named(blob, name) {
  return new File([blob], name, { type: blob.type });
}

/** An object URL of SVG text, or of a Blob (a PNG) as it is. */
function pictureUrl(picture) {
  return URL.createObjectURL(picture instanceof Blob ? picture : new Blob([picture], { type: "image/svg+xml" }));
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

// The camera in use (`camera`), the one Reset returns to (`fitCamera`: the fit, or the first
// framing) and where each came from (`origin`: {kind: framing | fit | import, label}).
const draft = {
  mesh: null, sketch: null, camera: null, fitCamera: null,
  origin: null, fitOrigin: null, adjusted: false, fit: null,
};

/**
 * Uploads an OBJ standing on `up` (`+y`, `+z`, …). The server keeps a mesh's first up axis
 * (the same bytes with another one are a 409), so standing a stored file on another axis
 * stores a copy: the same OBJ with a comment line naming the axis, another mesh id.
 */
async function uploadMesh(blob, name, up = "+y") {
  let view;
  let copy = false;
  try {
    view = await api.uploadMesh(named(blob, name), { up });
  } catch (e) {
    if (!(e instanceof ApiError) || e.status !== 409) throw e;
    const marked = new Blob([blob, `\n# stood on ${up} by the human-perspective studio\n`], { type: "text/plain" });
    view = await api.uploadMesh(named(marked, name), { up });
    copy = true;
  }
  const bounds = cam.objBounds(await blob.text());
  if (!bounds) throw new Error(`${name}: no vertices found`);
  const upAxis = view.up_axis || up;
  return { id: view.id, name, faces: view.faces, bounds, radius: cam.radiusOf(bounds), up: upAxis, copy };
}

/** The training mesh's up vector (the turntable's axis), +y without a mesh. */
function meshUp() {
  return cam.upVector((draft.mesh && draft.mesh.up) || "+y");
}

/**
 * Refuses a PNG or JPEG that is cut short (an interrupted download or copy): a browser shows
 * the part that arrived, but the server cannot decode it, so it is refused now rather than
 * when training starts. A PNG ends with its IEND chunk, a JPEG with the EOI marker.
 */
async function checkComplete(blob, name) {
  const head = new Uint8Array(await blob.slice(0, 8).arrayBuffer());
  const tail = new Uint8Array(await blob.slice(Math.max(0, blob.size - 12)).arrayBuffer());
  const isPng = head.length === 8 && head[0] === 0x89 && head[1] === 0x50 && head[2] === 0x4e && head[3] === 0x47;
  const isJpeg = head.length >= 3 && head[0] === 0xff && head[1] === 0xd8 && head[2] === 0xff;
  const text = String.fromCharCode(...tail);
  if (isPng && !text.includes("IEND")) {
    throw new Error(`${name}: the PNG is cut short (no IEND chunk at its end): the file is incomplete`);
  }
  // Some writers pad after the marker; it is within the last bytes.
  const jpegEnds = [...tail.keys()].some((i) => tail[i] === 0xff && tail[i + 1] === 0xd9);
  if (isJpeg && !jpegEnds) {
    throw new Error(`${name}: the JPEG is cut short (no end-of-image marker): the file is incomplete`);
  }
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
  await checkComplete(blob, name);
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
  if (mesh) {
    const copy = mesh.copy ? ", a copy: the file was stored before on another up axis" : "";
    parts.push(`mesh ${mesh.name} (${mesh.faces} faces, standing on ${mesh.up}${copy})`);
  }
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
    if (draft.camera) {
      setCamera({ ...draft.camera, image }, { record: false });
    } else {
      cameraHistory.length = 0;
      draft.fit = null;
      showFitSummary(null);
      setCamera(cam.framing(mesh.bounds, image, 40, meshUp()), {
        reference: true, record: false, origin: { kind: "framing", label: "the first framing" },
      });
    }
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
    const drawing = await api.contours({ mesh_id: draft.mesh.id, camera, format: "json" });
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

// The cameras before the last changes, newest last (Undo). Changes closer together than
// GESTURE_MS are one gesture (a drag, a slider's slide, a burst of wheel steps): one entry.
const cameraHistory = [];
const HISTORY_LENGTH = 30;
const GESTURE_MS = 600;
let lastCameraChange = 0;

/**
 * Makes `camera` the one in use and draws its contours. `record`: `"gesture"` (a change by
 * hand, coalesced), `"step"` (a fit, an import, a reset: always its own entry) or false;
 * `origin` says where a camera that is not a hand change came from; `reference` makes it
 * the camera Reset returns to.
 */
function setCamera(camera, { reference = false, record = "gesture", origin = null } = {}) {
  const looked = cam.withDepthRange(cam.lookAt(camera, draft.mesh ? 2 * draft.mesh.radius : 3), draft.mesh ? draft.mesh.radius : 1);
  const now = performance.now();
  if (record && draft.camera && (record === "step" || now - lastCameraChange > GESTURE_MS)) {
    cameraHistory.push({ camera: draft.camera, origin: draft.origin, adjusted: draft.adjusted });
    if (cameraHistory.length > HISTORY_LENGTH) cameraHistory.shift();
  }
  if (record) lastCameraChange = record === "step" ? 0 : now;
  draft.camera = looked;
  if (origin) {
    draft.origin = origin;
    draft.adjusted = false;
  } else if (record === "gesture") {
    draft.adjusted = true;
  }
  if (reference) {
    draft.fitCamera = looked;
    draft.fitOrigin = draft.origin;
  }
  showCamera();
  contoursRequests.set(looked);
}

/** The camera in use on the page: sliders, the line saying what it is, its JSON, Train's note. */
function showCamera() {
  const camera = draft.camera;
  const fov = camera.projection && camera.projection.fov_y_deg;
  if (fov) {
    $("fov").value = String(fov);
    $("fov-value").textContent = `${Number(fov).toFixed(1)}°`;
  }
  const rollNow = cam.rollAbout(camera, meshUp());
  $("roll").value = String(rollNow);
  $("roll-value").textContent = `${rollNow.toFixed(1)}°`;
  const origin = draft.origin ? draft.origin.label : "a camera";
  $("camera-state").textContent = `In use: ${origin}${draft.adjusted ? ", adjusted by hand" : ""}` +
    `${fov ? ` · field of view ${Number(fov).toFixed(1)}°` : ""} · roll ${rollNow.toFixed(1)}°.`;
  if (document.activeElement !== $("camera-json")) $("camera-json").value = JSON.stringify(camera, null, 2);
  $("camera-undo").disabled = !cameraHistory.length;
  $("camera-reset").disabled = !draft.fitCamera || JSON.stringify(camera) === JSON.stringify(draft.fitCamera);
  showTrainNote();
}

function undoCamera() {
  const last = cameraHistory.pop();
  if (!last) return;
  setCamera(last.camera, { record: false });
  draft.origin = last.origin;
  draft.adjusted = last.adjusted;
  showCamera();
}

function resetCamera() {
  if (!draft.fitCamera) return;
  setCamera(draft.fitCamera, { record: "step", origin: draft.fitOrigin });
}

/** Camera JSON from the text box or a file, checked by the server (its 422 names the field),
 * becomes the camera in use. */
async function importCamera(text, source) {
  await guarded("camera-error", async () => {
    let camera;
    try {
      camera = JSON.parse(text);
    } catch (e) {
      throw new Error(`${source}: not JSON (${e.message})`);
    }
    const { width, height } = draft.sketch.size;
    const image = camera && camera.image;
    if (image && (image.width !== width || image.height !== height)) {
      throw new Error(`${source}: its image is ${image.width}×${image.height} px, the sketch's ${width}×${height}`);
    }
    await api.contours({ mesh_id: draft.mesh.id, camera, format: "json" });
    setCamera(camera, { record: "step", origin: { kind: "import", label: `the camera imported from ${source}` } });
  });
}

function exportCamera() {
  const blob = new Blob([JSON.stringify(draft.camera, null, 2)], { type: "application/json" });
  download(URL.createObjectURL(blob), "camera.json");
}

async function fitCamera() {
  const button = $("fit-camera");
  button.disabled = true;
  button.textContent = "Fitting…";
  await guarded("fit-error", async () => {
    const fit = await api.fitCamera({
      mesh_id: draft.mesh.id,
      sketch: named(draft.sketch.blob, draft.sketch.name),
      fov_y_deg: $("fit-keep-fov").checked ? $("fov").value : undefined,
    });
    draft.fit = fit;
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
          const origin = { kind: "fit", label: `the fit's ${c.label.toLowerCase()}` };
          setCamera(c.camera, { reference: true, record: "step", origin });
        });
        return b;
      }),
    );
    setCamera(fit.camera, { reference: true, record: "step", origin: { kind: "fit", label: "the fit's best camera" } });
    showFitSummary(fit);
  });
  button.disabled = false;
  button.textContent = "Fit automatically";
}

// What a fit's numbers mean. The server warns (`low_fit_confidence`) below a confidence of
// LOW_CONFIDENCE (`FitParams::low_confidence`); a residual of half its truncation (2% of
// the diagonal, `FitParams::truncation_norm` 0.04) is no fit at all, so one past half of
// that means the lines do not lie on the strokes.
const LOW_CONFIDENCE = 0.5;
const GOOD_CONFIDENCE = 0.7;
const FAR_RESIDUAL = 0.01;

/** A fit's verdict: `good`, `doubtful` or `mismatch`, and its words. */
function fitVerdict(fit) {
  if (fit.confidence >= GOOD_CONFIDENCE) return { kind: "good", words: "good" };
  if (fit.confidence >= LOW_CONFIDENCE) return { kind: "doubtful", words: "doubtful" };
  if (fit.residual >= FAR_RESIDUAL) return { kind: "mismatch", words: "the drawing does not match this mesh" };
  return { kind: "doubtful", words: "doubtful: another view fits nearly as well" };
}

/** The residual in pixels of the sketch and in words. */
function residualWords(residual) {
  const { width, height } = draft.sketch.size;
  const px = residual * Math.hypot(width, height);
  const how = residual < 0.005 ? "the contours lie on the strokes"
    : residual < FAR_RESIDUAL ? "the contours lie near the strokes" : "the contours miss the strokes";
  return `residual ${(residual * 100).toFixed(2)}% of the diagonal (about ${px.toFixed(1)} px: ${how})`;
}

/** The fit's numbers where the decision is made: its verdict, residual, confidence, the
 * field of view's interval, and the warnings (kept until the next fit, not overwritten by
 * captions). */
function showFitSummary(fit) {
  const verdict = $("fit-verdict");
  verdict.hidden = !fit;
  if (!fit) {
    $("fit-summary").textContent = "";
    $("fit-warnings").replaceChildren();
    $("fit-alternatives").replaceChildren();
    return;
  }
  const v = fitVerdict(fit);
  verdict.className = `verdict ${v.kind}`;
  verdict.textContent = `Fit: ${v.words}. Confidence ${fit.confidence.toFixed(2)}, ${residualWords(fit.residual)}.`;
  const fov = fit.camera.projection && fit.camera.projection.fov_y_deg;
  let text = `Fitted in ${fit.seconds.toFixed(1)} s.`;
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
  $("fit-warnings").replaceChildren(...warningItems(fit.warnings));
}

/** Warnings (`{code, message}`) as list items. */
function warningItems(warnings) {
  return (warnings || []).map((w) => {
    const li = document.createElement("li");
    li.dataset.code = w.code;
    li.textContent = w.message;
    return li;
  });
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
    const now = cam.rollAbout(draft.camera, meshUp());
    setCamera(cam.roll(draft.camera, ((Number($("roll").value) - now) * Math.PI) / 180));
  });
  $("show-contours").addEventListener("change", () => contoursRequests.set(draft.camera));
  $("camera-undo").addEventListener("click", undoCamera);
  $("camera-reset").addEventListener("click", resetCamera);
  $("camera-apply").addEventListener("click", () => importCamera($("camera-json").value, "the text box"));
  $("camera-download").addEventListener("click", exportCamera);
  $("camera-file").addEventListener("change", async () => {
    const file = $("camera-file").files[0];
    if (file) await importCamera(await file.text(), file.name);
    $("camera-file").value = "";
  });
}

// ---- 3 · training -------------------------------------------------------------------------

let chart;
let runningJob = null;
const SKIPPED = "skipped: its rotated views already agree with the model";

/** Whether the camera in use was never aligned with the sketch: the first framing, untouched. */
function neverAligned() {
  return draft.origin && draft.origin.kind === "framing" && !draft.adjusted;
}

/** Train's note: which camera the training uses, and that a never aligned one is fitted first. */
function showTrainNote() {
  const note = $("train-camera-note");
  const fitFirst = neverAligned();
  $("train").textContent = fitFirst ? "Train (fitting the camera first)" : "Train";
  const verdict = draft.origin && draft.origin.kind === "fit" && draft.fit ? fitVerdict(draft.fit) : null;
  const unsure = verdict && verdict.kind !== "good";
  note.classList.toggle("caution", Boolean(fitFirst || unsure || (draft.origin && draft.origin.kind === "framing")));
  if (fitFirst) {
    note.textContent = "The camera was never aligned with the sketch: the server fits it first (stage " +
      "fitting_camera), as Fit automatically does. Fit it above to see and check it before training.";
  } else if (draft.origin && draft.origin.kind === "framing") {
    note.textContent = "Trains in the camera set by hand; it was never fitted (Fit automatically to compare).";
  } else if (draft.origin) {
    const fit = verdict ? ` (fit: ${verdict.words})` : "";
    const check = unsure ? " Check the mesh, the sketch and the camera before training." : "";
    note.textContent = `Trains in ${draft.origin.label}${fit}${draft.adjusted ? ", adjusted by hand" : ""}.${check}`;
  } else {
    note.textContent = "";
  }
}

function trainingConfig() {
  const kind = $("train-config").value;
  if (kind === "quick") return QUICK_CONFIG;
  if (kind === "custom") {
    try {
      return JSON.parse($("train-config-json").value || "{}");
    } catch (e) {
      throw new Error(`the configuration is not JSON (${e.message})`);
    }
  }
  return null;
}

async function train() {
  $("train").disabled = true;
  const fitFirst = neverAligned();
  const started = await guarded("train-error", async () => {
    return api.createTrainingJob({
      mesh_id: draft.mesh.id,
      sketch: named(draft.sketch.blob, draft.sketch.name),
      camera: fitFirst ? "auto" : draft.camera,
      image: fitFirst ? draft.sketch.size : undefined,
      config: trainingConfig(),
      // Named when it is posted: the job keeps the name through a reload, and its model takes it.
      name: $("model-name").value.trim() || undefined,
    });
  });
  $("train").disabled = false;
  if (started) await watchJob(started);
}

/** A job's name as lists show it. */
function jobLabel(job) {
  return job.name || `job ${job.id.slice(0, 8)}`;
}

/** Follows `job` in the training panel (progress, loss chart, stages) to its end, and shows
 * its model's verdict; any job, also one started before the page was loaded. */
async function watchJob(job) {
  // One job at a time: the panel follows it to its end (or its cancel).
  if (runningJob) return;
  runningJob = job.id;
  $("train").disabled = true;
  $("training").hidden = false;
  $("training").dataset.jobId = job.id;
  $("training-title").textContent = `Following ${jobLabel(job)}.`;
  $("training-result").hidden = true;
  $("cancel-training").hidden = false;
  chart.clear();
  $("training-stages").replaceChildren();
  $("training-progress").value = job.progress || 0;
  $("training-stage").textContent = job.status === "queued" ? "Queued…" : `${job.status}…`;
  loadJobs();
  const end = await guarded("jobs-error", () => followJob(job.id));
  $("cancel-training").hidden = true;
  $("train").disabled = false;
  runningJob = null;
  loadJobs();
  if (!end) return;
  if (end.status === "succeeded" && end.model_id) {
    $("training-stage").textContent = `Done in ${end.training_seconds.toFixed(1)} s: model ${end.model_id.slice(0, 8)}… `;
    const open = document.createElement("a");
    open.href = `#models`;
    open.textContent = "Explore it";
    open.id = "open-model";
    open.addEventListener("click", () => {
      pendingModel = end.model_id;
    });
    await guarded("jobs-error", async () => showTrainingResult(await api.model(end.model_id)));
    $("training-stage").append(open);
  } else {
    $("training-stage").textContent = `Training ${end.status}${end.error ? `: ${end.error}` : ""}.`;
  }
}

/** The stage list under the chart: one line a stage, `text` its latest state. */
function stageLine(stage, text) {
  const list = $("training-stages");
  let item = [...list.children].find((li) => li.dataset.stage === stage);
  if (!item) {
    item = document.createElement("li");
    item.dataset.stage = stage;
    list.append(item);
  }
  item.textContent = `${stage}: ${text}`;
  item.classList.toggle("skipped", text.startsWith("skipped"));
}

/** Follows the job's events (Server-Sent Events) to its end; resolves to the ended job. */
async function followJob(id) {
  let timedOut = false;
  const ended = await api.events(id, (name, event) => {
    if (name === "progress") {
      $("training-progress").value = event.progress || 0;
      // A stage reported with 0 iterations was skipped (an augmentation round whose rotated
      // views already agree with the model), as the CLI says.
      const skipped = Boolean(event.stage && event.stage.startsWith("augmentation.") && event.iterations === 0);
      const iter = event.iterations ? ` · iteration ${event.iteration} of ${event.iterations}` : "";
      const loss = event.loss != null && !skipped ? ` · loss ${Number(event.loss).toPrecision(3)}` : "";
      const what = skipped ? `: ${SKIPPED}` : iter;
      $("training-stage").textContent = `${event.status}${event.stage ? ` · ${event.stage}` : ""}${what}${loss}`;
      if (event.stage && event.stage !== "done") {
        const done = event.iterations ? `${event.iteration} of ${event.iterations} iterations` : "…";
        stageLine(event.stage, skipped ? SKIPPED : done);
      }
      if (!skipped) chart.push(event.progress || 0, event.loss_terms, event.stage);
      else chart.mark(event.progress || 0, `${event.stage.replace("augmentation.", "")} skipped`);
    } else if (name === "end") {
      $("training-progress").value = event.status === "succeeded" ? 1 : $("training-progress").value;
    } else if (name === "timeout") {
      timedOut = true;
    }
  });
  if (timedOut) throw new Error("the event stream timed out; the job goes on (see Models)");
  if (!ended) throw new Error("the event stream ended before the job did");
  return ended;
}

async function cancelJob(id) {
  await guarded("jobs-error", () => api.cancelTrainingJob(id));
  loadJobs();
}

async function cancelTraining() {
  if (runningJob) await cancelJob(runningJob);
}

/** A button in a list row. */
function rowButton(text, onClick) {
  const button = document.createElement("button");
  button.type = "button";
  button.textContent = text;
  button.addEventListener("click", onClick);
  return button;
}

/** The latest jobs, newest first, each with what can be done to it: follow and cancel one
 * that has not ended (after a reload too), delete one that has. The newest unfinished job
 * is followed when nothing is. */
async function loadJobs() {
  const page = await guarded("jobs-error", () => api.trainingJobs({ order: "desc", limit: 8 }));
  if (!page) return;
  const list = $("job-list");
  list.replaceChildren(...page.items.map((job) => {
    const li = document.createElement("li");
    li.dataset.jobId = job.id;
    li.dataset.status = job.status;
    const label = document.createElement("strong");
    label.textContent = jobLabel(job);
    const running = job.status === "queued" || job.status === "running";
    const state = running ? `${job.status}, ${Math.round((job.progress || 0) * 100)}%`
      : `${job.status}${job.error ? `: ${job.error}` : ""}`;
    li.append(label, ` · ${state} · ${new Date(job.created_at).toLocaleString()} `);
    if (running) {
      // The followed job's Cancel is the panel's, under the list.
      if (runningJob === job.id) li.append("(followed below)");
      else {
        if (!runningJob) li.append(rowButton("Follow", () => watchJob(job)));
        li.append(rowButton("Cancel", () => cancelJob(job.id)));
      }
    } else {
      if (job.model_id) {
        li.append(rowButton("Explore", () => {
          pendingModel = job.model_id;
          location.hash = "#models";
        }));
      }
      li.append(rowButton("Delete", async () => {
        await guarded("jobs-error", () => api.deleteTrainingJob(job.id));
        loadJobs();
      }));
    }
    return li;
  }));
  if (!page.items.length) list.textContent = "No training jobs yet.";
  const unfinished = page.items.find((j) => j.status === "queued" || j.status === "running");
  if (unfinished && !runningJob) watchJob(unfinished);
}

/** The trained model's verdict next to the training: alignment ratio, warnings, and which
 * augmentation rounds ran (the model's record is the whole truth; the events are sampled). */
function showTrainingResult(model) {
  const metrics = metricsOf(model);
  for (const item of $("training-stages").children) {
    const ran = item.textContent.match(/: \d+ of (\d+) iterations$/);
    if (ran) item.textContent = `${item.dataset.stage}: ${ran[1]} iterations, done`;
  }
  for (const round of metrics.augmentation || []) {
    stageLine(round.stage, round.trained ? `trained (${round.views} rotated views)` : SKIPPED);
  }
  $("training-result").hidden = false;
  showModelQuality(model, $("result-verdict"), $("result-warnings"));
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

/** The model's alignment ratio: chamfer(its drawing, sketch) / chamfer(plain perspective,
 * sketch) in its training view (SPEC §9); null when unknown. */
function alignmentOf(model) {
  const ratio = (metricsOf(model).training_view || {}).alignment_ratio;
  return Number.isFinite(ratio) ? ratio : null;
}

/** What an alignment ratio means, in one line. */
function alignmentWords(ratio) {
  if (ratio < 1) {
    const closer = Math.round((1 - ratio) * 100);
    return `the model draws ${closer}% closer to the sketch than plain perspective`;
  }
  return "the model draws no closer to the sketch than plain perspective: do not trust it";
}

function parsedWarnings(model) {
  try {
    const w = typeof model.warnings === "string" ? JSON.parse(model.warnings) : model.warnings;
    return Array.isArray(w) ? w : [];
  } catch {
    return [];
  }
}

/** A model's alignment ratio with its meaning, and its warnings, into `verdict` and `list`. */
function showModelQuality(model, verdict, list) {
  const ratio = alignmentOf(model);
  const warnings = parsedWarnings(model);
  const kind = ratio == null ? "" : ratio >= 1 ? "mismatch" : warnings.length ? "doubtful" : "good";
  verdict.className = `verdict ${kind}`;
  verdict.textContent = ratio == null ? "No alignment ratio recorded for this model."
    : `Alignment ratio ${ratio.toFixed(3)}: ${alignmentWords(ratio)} (below 1 is better).`;
  list.replaceChildren(...warningItems(warnings));
}

async function loadModels(more = false) {
  await guarded("models-error", async () => {
    const page = await api.models({ order: "desc", limit: 20, cursor: more && cursor ? cursor : undefined });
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
        const ratio = alignmentOf(m);
        const strong = document.createElement("strong");
        strong.textContent = labelOf(m);
        const quality = document.createElement("span");
        quality.className = `alignment ${ratio != null && ratio < 1 ? "" : "mismatch"}`;
        const gain = ratio < 1 ? `${Math.round((1 - ratio) * 100)}% closer than perspective` : "no gain";
        quality.textContent = ratio != null ? `alignment ratio ${ratio.toFixed(3)} (${gain})` : "no alignment ratio";
        const warned = parsedWarnings(m).length;
        text.append(strong, document.createElement("br"), new Date(m.created_at).toLocaleString(),
          document.createElement("br"), quality, warned ? ` · ${warned} warning${warned > 1 ? "s" : ""}` : "");
        button.append(img, text);
        button.addEventListener("click", () => selectModel(m));
        li.append(button);
        api.render(m.id).then((svg) => setImage(img, pictureUrl(svg)), () => {});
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

/** The explored view: the sliders, the layers ticked, the other mesh and its turn. */
function exploreView() {
  const layers = [...document.querySelectorAll("input[name=layer]:checked")].map((c) => c.value);
  const view = {
    azimuth_deg: $("azimuth").value, elevation_deg: $("elevation").value, layers: layers.length ? layers : ["deviated"],
  };
  if (explore.meshId) {
    view.mesh_id = explore.meshId;
    const turn = Number($("turn").value) || 0;
    if (turn) view.turn_deg = String(turn);
  }
  return view;
}

const exploreRequests = new Latest(async (view) => {
  await guarded("explore-error", async () => {
    const started = performance.now();
    const url = pictureUrl(await api.render(selected.id, view));
    setImage($("explore-image"), url);
    $("explore-caption").textContent = `azimuth ${$("azimuth").value}°, elevation ${$("elevation").value}° · ` +
      `${(performance.now() - started).toFixed(0)} ms`;
  });
});

function redrawExplore() {
  stopTurntable();
  $("azimuth-value").textContent = `${$("azimuth").value}°`;
  $("elevation-value").textContent = `${$("elevation").value}°`;
  if (selected) exploreRequests.set(exploreView());
}

function selectModel(model) {
  selected = model;
  explore.meshId = null;
  $("explore").hidden = false;
  $("explore-title").textContent = labelOf(model);
  $("model-label").value = model.name || "";
  stopTurntable();
  showModelQuality(model, $("model-quality"), $("model-warnings"));
  $("delete-model").textContent = "Delete";
  $("model-origin").textContent = "";
  api.mesh(model.mesh_id).then(
    (mesh) => {
      if (selected !== model) return;
      const file = mesh.file_name ? `${mesh.file_name}, ` : "";
      $("model-origin").textContent = `Trained on ${file}${mesh.faces} faces, standing on ${mesh.up_axis}.`;
    },
    // The training mesh may have been deleted since; the model carries its own copy.
    () => {
      if (selected === model) $("model-origin").textContent = "Trained on a mesh no longer stored.";
    },
  );
  const m = metricsOf(model).training_view || {};
  const parts = Object.entries(m).filter(([k, v]) => typeof v === "number" && k !== "alignment_ratio")
    .map(([k, v]) => `${k.replaceAll("_", " ")} ${Number(v).toPrecision(3)}`);
  $("model-metrics").textContent = parts.join(" · ");
  for (const b of document.querySelectorAll(".model")) b.setAttribute("aria-pressed", b.dataset.modelId === model.id ? "true" : "false");
  redrawExplore();
}

/** Imports a `.hpm` file as a new model and opens it. */
async function importModel() {
  const file = $("import-model").files[0];
  if (!file) return;
  await guarded("models-error", async () => {
    const model = await api.importModel(file);
    pendingModel = model.id;
    $("import-model").value = "";
    await loadModels();
  });
}

/** Deletes the model shown, on a second click (the first asks). */
async function deleteModel() {
  const button = $("delete-model");
  if (button.textContent === "Delete") {
    button.textContent = "Click again to delete";
    setTimeout(() => {
      button.textContent = "Delete";
    }, 4000);
    return;
  }
  const gone = await guarded("explore-error", async () => {
    await api.deleteModel(selected.id);
    return true;
  });
  if (!gone) return;
  selected = null;
  $("explore").hidden = true;
  await loadModels();
}

async function saveLabel() {
  const name = $("model-label").value.trim();
  const updated = await guarded("label-error", () => api.renameModel(selected.id, name || null));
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
    const mesh = await uploadMesh(file, file.name, $("other-mesh-up").value);
    explore.meshId = mesh.id;
    redrawExplore();
  });
}

// The turntable: the API's views of a whole turn (every 15°) at the sliders' elevation,
// cycled in the picture until paused or a control moves.
const turntable = { timer: null, frames: [], index: 0, generation: 0 };
const TURNTABLE_FRAME_MS = 160;

function stopTurntable() {
  turntable.generation++;
  if (turntable.timer) clearInterval(turntable.timer);
  turntable.timer = null;
  for (const f of turntable.frames) URL.revokeObjectURL(f.url);
  turntable.frames = [];
  $("turntable-play").textContent = "Play turntable";
  $("turntable-play").setAttribute("aria-pressed", "false");
  $("turntable-status").textContent = "";
}

async function playTurntable() {
  if (turntable.timer || !selected) {
    stopTurntable();
    if (selected) exploreRequests.set(exploreView());
    return;
  }
  const generation = ++turntable.generation;
  $("turntable-play").textContent = "Pause";
  $("turntable-play").setAttribute("aria-pressed", "true");
  $("turntable-status").textContent = "Drawing the turn…";
  await guarded("explore-error", async () => {
    const layers = [...document.querySelectorAll("input[name=layer]:checked")].map((c) => c.value)
      .filter((l) => l !== "sketch"); // the sketch exists in the training view only
    const { mesh_id, turn_deg } = exploreView();
    const started = performance.now();
    const table = await api.turntable(selected.id, {
      azimuth_from_deg: -180, azimuth_to_deg: 165, azimuth_step_deg: 15,
      elevation_deg: $("elevation").value, layers: layers.length ? layers : ["deviated"], mesh_id, turn_deg,
    });
    if (generation !== turntable.generation) return;
    turntable.frames = table.views.map((v) => ({
      azimuth: v.azimuth_deg,
      url: URL.createObjectURL(new Blob([v.svg], { type: "image/svg+xml" })),
    }));
    turntable.index = turntable.frames.findIndex((f) => f.azimuth >= Number($("azimuth").value));
    if (turntable.index < 0) turntable.index = 0;
    const seconds = ((performance.now() - started) / 1000).toFixed(1);
    const show = () => {
      const frame = turntable.frames[turntable.index];
      $("explore-image").src = frame.url;
      $("explore-caption").textContent = `turntable: azimuth ${frame.azimuth}°, elevation ${$("elevation").value}°`;
      $("turntable-status").textContent = `azimuth ${frame.azimuth}° · frame ${turntable.index + 1} of ` +
        `${turntable.frames.length} (drawn in ${seconds} s)`;
      turntable.index = (turntable.index + 1) % turntable.frames.length;
    };
    show();
    turntable.timer = setInterval(show, TURNTABLE_FRAME_MS);
  });
  if (generation === turntable.generation && !turntable.timer) stopTurntable();
}

async function downloadAs(kind) {
  if (!selected) return;
  await guarded("explore-error", async () => {
    const base = `${labelOf(selected).replace(/[^\w.-]+/g, "_")}`;
    if (kind === "hpm") {
      download(URL.createObjectURL(await api.downloadModel(selected.id)), `${base}.hpm`);
    } else {
      const url = pictureUrl(await api.render(selected.id, { ...exploreView(), format: kind }));
      download(url, `${base}-az${$("azimuth").value}-el${$("elevation").value}.${kind}`);
    }
  });
}

// ---- compare ------------------------------------------------------------------------------

async function loadCompare() {
  await guarded("compare-error", async () => {
    const page = await api.models({ order: "desc", limit: 100 });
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

const OVERLAY_COLOURS = { a: "#1f6feb", b: "#d1242f" };

/** A render's SVG recoloured for the overlay: the model's own lines in `colour`; without
 * the white ground when `transparent` (the upper picture). */
function recoloured(svgText, colour, transparent) {
  const doc = new DOMParser().parseFromString(svgText, "image/svg+xml");
  const deviated = doc.getElementById("deviated");
  if (deviated) deviated.setAttribute("stroke", colour);
  if (transparent) for (const rect of doc.querySelectorAll("svg > rect")) rect.remove();
  const text = new XMLSerializer().serializeToString(doc);
  return URL.createObjectURL(new Blob([text], { type: "image/svg+xml" }));
}

const compareRequests = new Latest(async ({ a, b, view, mode }) => {
  await guarded("compare-error", async () => {
    const names = {};
    for (const [side, id] of [["a", a], ["b", b]]) {
      const select = $(`compare-${side}`);
      names[side] = select.options[select.selectedIndex]?.textContent || id;
    }
    $("compare-overlay").hidden = mode !== "overlay";
    $("compare-pair").hidden = mode === "overlay";
    if (mode === "overlay") {
      // The right model over the left one; the analytic and sketch layers are the left's.
      const [ta, tb] = await Promise.all([api.render(a, view), api.render(b, { ...view, layers: "deviated" })]);
      setImage($("compare-overlay-a"), recoloured(ta, OVERLAY_COLOURS.a, false));
      setImage($("compare-overlay-b"), recoloured(tb, OVERLAY_COLOURS.b, true));
      $("compare-overlay-caption").textContent = `Blue: ${names.a}. Red: ${names.b}, drawn over it.`;
      return;
    }
    const [ua, ub] = await Promise.all([api.render(a, view).then(pictureUrl), api.render(b, view).then(pictureUrl)]);
    setImage($("compare-image-a"), ua);
    setImage($("compare-image-b"), ub);
    $("compare-caption-a").textContent = names.a;
    $("compare-caption-b").textContent = names.b;
  });
});

function redrawCompare() {
  $("compare-azimuth-value").textContent = `${$("compare-azimuth").value}°`;
  $("compare-elevation-value").textContent = `${$("compare-elevation").value}°`;
  const [a, b] = [$("compare-a").value, $("compare-b").value];
  const layers = [...document.querySelectorAll("input[name=compare-layer]:checked")].map((c) => c.value);
  const view = {
    azimuth_deg: $("compare-azimuth").value, elevation_deg: $("compare-elevation").value,
    layers: layers.length ? layers : ["deviated"],
  };
  if (a && b) compareRequests.set({ a, b, view, mode: $("compare-mode").value });
}

// ---- start --------------------------------------------------------------------------------

function wire() {
  chart = new LossChart($("loss-chart"), $("loss-legend"));
  $("token").value = storedToken();
  $("token").addEventListener("change", () => {
    storeToken($("token").value.trim());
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
  $("refresh-jobs").addEventListener("click", loadJobs);
  $("import-model").addEventListener("change", importModel);
  $("delete-model").addEventListener("click", deleteModel);
  $("more-models").addEventListener("click", () => loadModels(true));
  for (const id of ["azimuth", "elevation"]) $(id).addEventListener("input", redrawExplore);
  for (const c of document.querySelectorAll("input[name=layer]")) c.addEventListener("change", redrawExplore);
  $("turn").addEventListener("change", redrawExplore);
  // The other mesh's up axis: the same choices as the training mesh's.
  $("other-mesh-up").replaceChildren(...[...$("mesh-up").options].map((o) => o.cloneNode(true)));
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
  $("compare-mode").addEventListener("change", redrawCompare);
  for (const c of document.querySelectorAll("input[name=compare-layer]")) c.addEventListener("change", redrawCompare);
  $("turntable-play").addEventListener("click", playTurntable);
  $("train-config").addEventListener("change", () => {
    $("train-config-json").hidden = $("train-config").value !== "custom";
  });
  showSection();
  loadJobs();
  document.body.dataset.ready = "true";
}

wire();

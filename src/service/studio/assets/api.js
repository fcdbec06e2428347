// human-perspective's JavaScript client: the API of openapi.yaml as one ES module with no
// dependencies and no build step. The server serves it at /client/v1/api.js, a stable URL
// (it changes only with the API's version), and the studio imports it from there.
//
//     import { Client } from "http://127.0.0.1:8080/client/v1/api.js";
//     const api = new Client({ token: "s3cret" });
//     const page = await api.models({ order: "desc" });
//
// Every method sends the token, turns an error answer (RFC 9457 problem+json) into an
// ApiError, retries a 429 or 503 after its Retry-After (a few times, a few seconds at most)
// and sends creating POSTs with an Idempotency-Key, the same one on each retry. Parameter
// and field names are the API's own (snake_case, as openapi.yaml spells them), like the
// objects it answers with. docs/javascript-client.md is the guide.

/** Tries after the first of a request answered 429 or 503. */
const DEFAULT_RETRIES = 2;
/** The longest Retry-After waited for, milliseconds; a longer one is the caller's to wait. */
const DEFAULT_MAX_RETRY_DELAY_MS = 10_000;
/** The wait when a 429 or 503 has no (readable) Retry-After, milliseconds. */
const RETRY_DELAY_WITHOUT_HEADER_MS = 1_000;
/** The statuses that mean "not now" (nothing was done): worth repeating after a while. */
const RETRYABLE = new Set([429, 503]);

// ---- the API's objects --------------------------------------------------------------------

/**
 * An error answer's body (RFC 9457 `application/problem+json`).
 * @typedef {object} Problem
 * @property {string} type Always `about:blank`: the status says what kind of problem it is.
 * @property {string} title The status's reason phrase (`Not Found`).
 * @property {number} status The HTTP status.
 * @property {string} detail What is wrong, precisely (the field, the value, the limit).
 */

/**
 * A page of a list; pass `next_cursor` as `cursor` (with the same `order`) for the next one.
 * @template T
 * @typedef {object} Page
 * @property {T[]} items
 * @property {string | null} next_cursor Null on the last page.
 */

/**
 * Listing parameters.
 * @typedef {object} ListQuery
 * @property {number} [limit] Items per page, 1–100 (default 20).
 * @property {string} [cursor] The previous page's `next_cursor`.
 * @property {"asc" | "desc"} [order] `asc`: oldest first (the default); `desc`: newest first.
 */

/**
 * A result delivered with a reservation.
 * @typedef {object} Warning
 * @property {string} code `low_fit_confidence`, `fov_at_bound`, `fov_poorly_determined`,
 *   `no_alignment_gain`.
 * @property {string} message What it means, for a person.
 */

/**
 * A camera (SPEC §3): the image size, a look-at view and a projection.
 * @typedef {object} Camera
 * @property {{width: number, height: number}} image Pixels.
 * @property {{eye: number[], target: number[], up: number[]}} view
 * @property {{type: "perspective" | "orthographic", fov_y_deg?: number}} projection
 */

/**
 * A stored mesh (`POST /v1/meshes`); its id is the SHA-256 of its OBJ bytes.
 * @typedef {object} Mesh
 * @property {string} id 64 lowercase hex digits.
 * @property {number} bytes Size of the OBJ file.
 * @property {number} vertices After welding duplicate positions.
 * @property {number} faces Triangles after triangulating polygons.
 * @property {string | null} file_name The file's name as first uploaded.
 * @property {string} up_axis `+y`, `+z`, … or `x,y,z`, from its first upload.
 * @property {string} created_at RFC 3339, UTC.
 */

/**
 * @typedef {"queued" | "running" | "succeeded" | "failed" | "cancelled"} JobStatus
 */

/**
 * One training iteration's unweighted loss terms (null when not finite).
 * @typedef {object} LossTerms
 * @property {number | null} data
 * @property {number | null} shape
 * @property {number | null} slope
 * @property {number | null} smoothness
 * @property {number | null} depth
 */

/**
 * What moves while a job trains: the data of its `progress` events.
 * @typedef {object} TrainingProgress
 * @property {JobStatus} status
 * @property {string | null} stage `fitting_camera`, `initial`, `augmentation.rounds[0]`, …;
 *   `done` when succeeded.
 * @property {number} progress Fraction of the training's iterations done, 0 to 1.
 * @property {number | null} iteration The stage's iteration, from 1.
 * @property {number | null} iterations Iterations the stage has.
 * @property {number | null} loss Current total loss.
 * @property {LossTerms | null} loss_terms
 */

/**
 * A training job (`POST /v1/training-jobs`) and its progress.
 * @typedef {TrainingProgress & {
 *   id: string, name: string | null, mesh_id: string, attempts: number,
 *   error: string | null, model_id: string | null, training_seconds: number,
 *   created_at: string, started_at: string | null, finished_at: string | null,
 *   updated_at: string
 * }} TrainingJob
 */

/**
 * One start of a training job.
 * @typedef {object} TrainingJobAttempt
 * @property {number} attempt From 1.
 * @property {string} replica `host:pidns:pid:nonce`.
 * @property {string} started_at
 * @property {string | null} ended_at
 * @property {string | null} outcome `succeeded`, `failed`, `cancelled`, `requeued`, …
 */

/**
 * A model as lists show it (without its training configuration).
 * @typedef {object} ModelSummary
 * @property {string} id A UUID.
 * @property {string | null} name Its label.
 * @property {string} kind The deviation's architecture.
 * @property {string} mesh_id The training mesh's SHA-256.
 * @property {string} up_axis The training mesh's up axis.
 * @property {Camera} training_camera
 * @property {CameraFit | null} camera_fit When the training camera was fitted.
 * @property {Warning[]} warnings What not to trust blindly about it.
 * @property {object} metrics SPEC §9: `training_view` (`alignment_ratio`, …) and `pairs`.
 * @property {string | null} job_id The job that trained it (null when imported).
 * @property {boolean} has_sketch Whether renders can draw the `sketch` layer.
 * @property {number} bytes Size of its `.hpm` file.
 * @property {string} created_at
 */

/**
 * A model's metadata, metrics and training configuration (`GET /v1/models/{id}`).
 * @typedef {ModelSummary & {config: object}} Model
 */

/**
 * A fitted camera (`POST /v1/camera-fits`).
 * @typedef {object} CameraFit
 * @property {Camera} camera
 * @property {number} residual Truncated chamfer of its contours to the strokes / diagonal.
 * @property {number} confidence 0–1.
 * @property {{camera: Camera, residual: number}[]} alternatives Up to 3 other views.
 * @property {number} seconds Wall time of the fit.
 * @property {[number, number] | null} [fov_interval_deg] The fields of view that fit as well.
 * @property {[number, number][]} [fov_profile] `[fov_y_deg, residual]` pairs.
 * @property {Warning[]} warnings
 */

/**
 * A drawing as JSON (SPEC §4): image size and curves of image points.
 * @typedef {object} Drawing
 * @property {{width: number, height: number}} image
 * @property {number} sample_spacing_px
 * @property {{kind: string, closed: boolean, points: number[][], points3d: number[][],
 *   analytic_points?: number[][]}[]} curves `analytic_points` in renders only.
 */

/**
 * A view of a model (`GET /v1/models/{id}/render`; with `camera`, the `POST`).
 * @typedef {object} RenderView
 * @property {number} [azimuth_deg] Turn the object about its up axis, degrees.
 * @property {number} [elevation_deg] Then tip it across the line of sight, degrees.
 * @property {string} [mesh_id] Draw this uploaded mesh instead of the training mesh.
 * @property {"training" | "file"} [placement]
 * @property {string} [turn_deg] `yaw` or `yaw,pitch`: turn that mesh (placement `training`).
 * @property {string | string[]} [layers] Of `deviated` (default), `analytic`, `sketch`.
 * @property {"svg" | "json" | "png"} [format] `svg` (default): text; `json`: a Drawing;
 *   `png`: a Blob.
 * @property {number} [scale] With `png`: the picture's size relative to the camera's image.
 * @property {Camera} [camera] Draw in this camera instead of the training camera.
 */

/**
 * A turn of views (`GET /v1/models/{id}/turntable`).
 * @typedef {object} TurntableView
 * @property {number} [azimuth_from_deg] Default -60.
 * @property {number} [azimuth_to_deg] Default 60.
 * @property {number} [azimuth_step_deg] Default 15 (at most 361 views).
 * @property {number} [elevation_deg]
 * @property {string} [mesh_id]
 * @property {"training" | "file"} [placement]
 * @property {string} [turn_deg]
 * @property {string | string[]} [layers]
 * @property {"json" | "png"} [format] `json` (default): a Turntable; `png`: an animated PNG Blob.
 * @property {number} [scale] With `png`.
 * @property {number} [frame_ms] With `png`: each frame's time, milliseconds.
 */

/**
 * @typedef {object} Turntable
 * @property {{azimuth_deg: number, elevation_deg: number, svg: string}[]} views In azimuth order.
 */

/**
 * A training job's form (`POST /v1/training-jobs`). A Blob is sent as a file (a File with
 * its name), an object as JSON, `image` `{width, height}` as `WIDTHxHEIGHT`.
 * @typedef {object} TrainingJobFields
 * @property {Blob} [mesh] An OBJ file (or `mesh_id`).
 * @property {string} [mesh_id] An uploaded mesh.
 * @property {Blob | Blob[]} sketch SVG, stroke JSON, PNG or JPEG; up to 4.
 * @property {Camera | "auto" | (Camera | "auto")[]} [camera] Default `auto`: fitted first.
 * @property {string | {width: number, height: number}} [image] With an automatic camera.
 * @property {"perspective" | "orthographic"} [projection] With an automatic camera.
 * @property {number} [fov_y_deg] With an automatic camera: fixed instead of fitted.
 * @property {number} [min_fit_confidence] With an automatic camera: fail below it.
 * @property {string} [up] With `mesh`: its up axis.
 * @property {object | string} [config] Training configuration; every field optional.
 * @property {string} [name] The job's label; its model takes it.
 * @property {boolean} [rescale_sketch] Scale a sketch drawn for another image size.
 */

/**
 * A camera fit's form (`POST /v1/camera-fits`).
 * @typedef {object} CameraFitFields
 * @property {Blob} [mesh] An OBJ file (or `mesh_id`).
 * @property {string} [mesh_id]
 * @property {Blob} sketch
 * @property {string | {width: number, height: number}} [image]
 * @property {Camera} [initial_camera] The search stays within 35° of it.
 * @property {string} [view_direction] `x,y,z` towards the eye.
 * @property {"perspective" | "orthographic"} [projection]
 * @property {number} [fov_y_deg] Fixed instead of fitted.
 * @property {number} [seed]
 */

/**
 * What every method takes last.
 * @typedef {object} CallOptions
 * @property {AbortSignal} [signal] Aborts the request (and a wait before a retry): the
 *   promise rejects with the signal's reason (an `AbortError`), not an ApiError.
 */

/**
 * What creating calls (meshes, training jobs, model imports) take besides.
 * @typedef {CallOptions & {idempotencyKey?: string}} CreateOptions `idempotencyKey`: the
 *   `Idempotency-Key` to send (default: a new random one per call); keep it to repeat the
 *   call later (after a reload) without creating twice.
 */

/**
 * @typedef {object} ClientOptions
 * @property {string} [baseUrl] The server, `http://host:8080` (default: the server this
 *   module was loaded from, over http(s); else the page's own origin).
 * @property {string | (() => string)} [token] The API token (`HP_API_TOKEN`), or a function
 *   giving it for each request; none: no `Authorization` header.
 * @property {typeof fetch} [fetch] The fetch to use (default: the global `fetch` as it is at
 *   each request, so a wrapper installed later is used too).
 * @property {number} [retries] Tries after the first when the answer is 429 or 503 (default 2).
 * @property {number} [maxRetryDelayMs] The longest `Retry-After` waited for (default 10 000);
 *   a longer one ends the call with its ApiError, whose `retryAfter` says when to try again.
 */

// ---- errors -------------------------------------------------------------------------------

/**
 * An error answer: the status and the problem's fields. A network failure (no answer: the
 * server is down, or CORS refused the page's origin) has status 0.
 */
export class ApiError extends Error {
  /**
   * @param {number} status The HTTP status; 0 when no answer came.
   * @param {string} title The problem's title (the status's reason phrase).
   * @param {string} detail What is wrong; the error's message.
   * @param {{type?: string, retryAfter?: number | null, problem?: Problem | null}} [more]
   */
  constructor(status, title, detail, { type = "about:blank", retryAfter = null, problem = null } = {}) {
    super(detail || `${status} ${title}`.trim());
    this.name = "ApiError";
    /** @type {number} */
    this.status = status;
    /** @type {string} */
    this.title = title;
    /** @type {string} */
    this.detail = this.message;
    /** @type {string} */
    this.type = type;
    /** @type {number | null} Seconds the server asked to wait before repeating (429, 503). */
    this.retryAfter = retryAfter;
    /** @type {Problem | null} The problem document as sent, when the body was one. */
    this.problem = problem;
  }
}

/** Milliseconds a `Retry-After` header asks for (delay-seconds or an HTTP date); null without. */
function retryAfterMs(value) {
  if (value == null) return null;
  const text = value.trim();
  if (/^\d+$/.test(text)) return Number(text) * 1000;
  // Neither delay-seconds nor an HTTP date (a fraction, say, which Date.parse would take
  // for a day in 2001): as if there were none.
  if (!/^[A-Za-z]{3}, /.test(text)) return null;
  const when = Date.parse(text);
  return Number.isNaN(when) ? null : Math.max(0, when - Date.now());
}

/** The ApiError of a non-2xx response. */
async function errorOf(response) {
  let body = null;
  try {
    body = JSON.parse(await response.text());
  } catch {
    // Not problem+json (a proxy's page): the status says enough.
  }
  const problem = body && typeof body === "object" ? body : null;
  const title = (problem && problem.title) || response.statusText || "";
  const waitMs = retryAfterMs(response.headers.get("Retry-After"));
  return new ApiError(response.status, title, (problem && problem.detail) || "", {
    type: (problem && problem.type) || "about:blank",
    retryAfter: waitMs == null ? null : waitMs / 1000,
    problem,
  });
}

function isAbort(error, signal) {
  return (signal && signal.aborted) || (error && error.name === "AbortError");
}

/** Resolves after `ms`, or rejects with the signal's reason when it aborts first. */
function sleep(ms, signal) {
  return new Promise((resolve, reject) => {
    if (signal && signal.aborted) {
      reject(signal.reason);
      return;
    }
    const onAbort = () => {
      clearTimeout(timer);
      reject(signal.reason);
    };
    const timer = setTimeout(() => {
      if (signal) signal.removeEventListener("abort", onAbort);
      resolve();
    }, ms);
    if (signal) signal.addEventListener("abort", onAbort, { once: true });
  });
}

// ---- encoding -----------------------------------------------------------------------------

/** A new `Idempotency-Key`: 128 random bits in hex (in any context, secure or not). */
export function newIdempotencyKey() {
  const bytes = crypto.getRandomValues(new Uint8Array(16));
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

/** Query parameters as a string: undefined and null left out, arrays comma-separated. */
function queryString(query) {
  const q = new URLSearchParams();
  for (const [name, value] of Object.entries(query || {})) {
    if (value === undefined || value === null) continue;
    q.set(name, Array.isArray(value) ? value.join(",") : String(value));
  }
  return q.toString();
}

/** A multipart form: Blobs as files, arrays as repeated fields, objects as JSON (`image`'s
 * `{width, height}` as `WIDTHxHEIGHT`), undefined and null left out. */
function formOf(fields) {
  const form = new FormData();
  for (const [name, value] of Object.entries(fields)) {
    for (const v of Array.isArray(value) ? value : [value]) {
      if (v === undefined || v === null) continue;
      if (v instanceof Blob) form.append(name, v);
      else if (name === "image" && typeof v === "object") form.append(name, `${v.width}x${v.height}`);
      else if (typeof v === "object") form.append(name, JSON.stringify(v));
      else form.append(name, String(v));
    }
  }
  return form;
}

const id = (value) => encodeURIComponent(value);

/** A render's answer as its format says: SVG text, JSON, or a Blob (PNG). */
async function decoded(response, format) {
  if (format === "json") return response.json();
  if (format === "png") return response.blob();
  return response.text();
}

/**
 * Reads a Server-Sent Events stream (`text/event-stream`), calling `onEvent(name, data)` per
 * event until the stream ends (or `onEvent` throws); the connection is closed either way.
 */
async function readEvents(response, onEvent) {
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  let endedInCr = false;
  try {
    for (;;) {
      let chunk;
      try {
        chunk = await reader.read();
      } catch (e) {
        if (e && e.name === "AbortError") throw e;
        throw new ApiError(0, "Network error", `the event stream broke off: ${e && e.message}`);
      }
      const { done } = chunk;
      if (done) return;
      // Lines end in LF, CRLF or CR; a CRLF may be split between chunks, so a chunk after one
      // that ended in CR (already a newline) drops its leading LF.
      let value = chunk.value;
      if (endedInCr && value.startsWith("\n")) value = value.slice(1);
      endedInCr = value.endsWith("\r");
      buffer += value.replace(/\r\n?/g, "\n");
      let end;
      while ((end = buffer.indexOf("\n\n")) >= 0) {
        const block = buffer.slice(0, end);
        buffer = buffer.slice(end + 2);
        let name = "message";
        const data = [];
        for (const line of block.split("\n")) {
          if (line.startsWith(":")) continue; // a keep-alive comment
          const colon = line.indexOf(":");
          const field = colon < 0 ? line : line.slice(0, colon);
          const text = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
          if (field === "event") name = text;
          else if (field === "data") data.push(text);
        }
        if (data.length) onEvent(name, data.join("\n"));
      }
    }
  } finally {
    reader.cancel().catch(() => {});
  }
}

/** The server that served this module (`/client/v1/api.js` is two levels down), over http(s). */
function moduleServer() {
  try {
    const here = new URL("../../", import.meta.url);
    return here.protocol === "http:" || here.protocol === "https:" ? here.href : "";
  } catch {
    return "";
  }
}

// ---- the client ---------------------------------------------------------------------------

/** The service's API: one method per `/v1` operation of openapi.yaml (and `request` for any route). */
export class Client {
  #fetch;

  /** @param {ClientOptions} [options] */
  constructor({
    baseUrl = moduleServer(),
    token = "",
    fetch,
    retries = DEFAULT_RETRIES,
    maxRetryDelayMs = DEFAULT_MAX_RETRY_DELAY_MS,
  } = {}) {
    /** The server's URL, without a trailing slash (`""`: the page's origin). */
    this.baseUrl = String(baseUrl).replace(/\/+$/, "");
    /** The API token, or a function giving it; may be changed at any time. */
    this.token = token;
    this.retries = retries;
    this.maxRetryDelayMs = maxRetryDelayMs;
    this.#fetch = fetch;
  }

  /**
   * One request to the API: `path` under the server (`/v1/models`), `query` parameters,
   * `body` FormData, a Blob, a string or a plain object (sent as JSON). Resolves to the
   * Response when it is 2xx or 304; otherwise rejects with an ApiError, after retrying a
   * 429 or 503 as the client's options say. For routes no method covers.
   * @param {string} method
   * @param {string} path
   * @param {CallOptions & {query?: object, body?: any, accept?: string,
   *   idempotencyKey?: string}} [options]
   * @returns {Promise<Response>}
   */
  async request(method, path, { query, body, accept, signal, idempotencyKey } = {}) {
    const headers = {};
    const token = typeof this.token === "function" ? this.token() : this.token;
    if (token) headers.Authorization = `Bearer ${token}`;
    if (accept) headers.Accept = accept;
    if (idempotencyKey) headers["Idempotency-Key"] = idempotencyKey;
    let payload = body;
    const raw = body instanceof FormData || body instanceof Blob || typeof body === "string";
    if (body !== undefined && !raw) {
      headers["Content-Type"] = "application/json";
      payload = JSON.stringify(body);
    }
    const q = queryString(query);
    const url = `${this.baseUrl}${path}${q ? `?${q}` : ""}`;
    // Called unbound: a browser's fetch refuses another `this`.
    const fetchOnce = this.#fetch || globalThis.fetch;
    for (let tries = 1; ; tries++) {
      let response;
      try {
        response = await fetchOnce(url, { method, headers, body: payload, signal });
      } catch (e) {
        if (isAbort(e, signal)) throw e;
        throw new ApiError(0, "Network error", `cannot reach the service: ${e.message}`);
      }
      if (response.ok || response.status === 304) return response;
      const error = await errorOf(response);
      const waitMs = error.retryAfter == null ? RETRY_DELAY_WITHOUT_HEADER_MS : error.retryAfter * 1000;
      if (!RETRYABLE.has(error.status) || tries > this.retries || waitMs > this.maxRetryDelayMs) throw error;
      await sleep(waitMs, signal);
    }
  }

  /**
   * {@link Client#request}'s answer as JSON.
   * @param {string} method
   * @param {string} path
   * @param {object} [options] As {@link Client#request}'s.
   * @returns {Promise<any>}
   */
  async json(method, path, options) {
    return (await this.request(method, path, options)).json();
  }

  /** A creating POST: its Idempotency-Key (one per call, the same on every retry). */
  #create(path, body, { idempotencyKey = newIdempotencyKey(), signal } = {}) {
    return this.json("POST", path, { body, idempotencyKey, signal });
  }

  // ---- meshes ----

  /**
   * Uploads an OBJ (a File keeps its name as the mesh's `file_name`). The same bytes again
   * give the stored mesh; with another `up` a 409.
   * @param {Blob} mesh
   * @param {CreateOptions & {up?: string}} [options] `up`: `+y` (default), `+z`, … or `x,y,z`.
   * @returns {Promise<Mesh>}
   */
  uploadMesh(mesh, { up, ...options } = {}) {
    return this.#create("/v1/meshes", formOf({ mesh, up }), options);
  }

  /** @param {ListQuery} [query] @param {CallOptions} [options] @returns {Promise<Page<Mesh>>} */
  meshes(query = {}, { signal } = {}) {
    return this.json("GET", "/v1/meshes", { query, signal });
  }

  /** @param {string} meshId @param {CallOptions} [options] @returns {Promise<Mesh>} */
  mesh(meshId, { signal } = {}) {
    return this.json("GET", `/v1/meshes/${id(meshId)}`, { signal });
  }

  /** 409 while a queued or running job trains on it. @returns {Promise<void>} */
  async deleteMesh(meshId, { signal } = {}) {
    await this.request("DELETE", `/v1/meshes/${id(meshId)}`, { signal });
  }

  // ---- training jobs ----

  /**
   * Queues a training job (202): its inputs are checked now, it trains later.
   * @param {TrainingJobFields} fields
   * @param {CreateOptions} [options]
   * @returns {Promise<TrainingJob>}
   */
  createTrainingJob(fields, options) {
    return this.#create("/v1/training-jobs", formOf(fields), options);
  }

  /**
   * @param {ListQuery & {status?: JobStatus}} [query]
   * @param {CallOptions} [options]
   * @returns {Promise<Page<TrainingJob>>}
   */
  trainingJobs(query = {}, { signal } = {}) {
    return this.json("GET", "/v1/training-jobs", { query, signal });
  }

  /**
   * The job; with `wait` (seconds, at most 25) the answer comes once it has ended, or after
   * that long with its state then (a long poll).
   * @param {string} jobId
   * @param {CallOptions & {wait?: number}} [options]
   * @returns {Promise<TrainingJob>}
   */
  trainingJob(jobId, { wait, signal } = {}) {
    return this.json("GET", `/v1/training-jobs/${id(jobId)}`, { query: { wait }, signal });
  }

  /** Cancels (harmless when it has ended). @returns {Promise<TrainingJob>} */
  cancelTrainingJob(jobId, { signal } = {}) {
    return this.json("POST", `/v1/training-jobs/${id(jobId)}/cancel`, { signal });
  }

  /** Deletes an ended job (its model stays); 409 for one still queued or running. */
  async deleteTrainingJob(jobId, { signal } = {}) {
    await this.request("DELETE", `/v1/training-jobs/${id(jobId)}`, { signal });
  }

  /** @returns {Promise<{items: TrainingJobAttempt[]}>} */
  trainingJobAttempts(jobId, { signal } = {}) {
    return this.json("GET", `/v1/training-jobs/${id(jobId)}/attempts`, { signal });
  }

  /**
   * Follows a job's live events (Server-Sent Events, read from fetch: unlike EventSource it
   * can send the token), calling `onEvent(name, data)` with each event's parsed data:
   * `progress` (TrainingProgress), `end` (the TrainingJob), `timeout` (`{detail}`: the
   * stream's time bound passed, the job goes on) or `error` (a Problem: the job was deleted).
   * Resolves when the stream closes, with the ended job, or null after a `timeout`
   * (call again to follow on); an `error` event rejects with its ApiError, and so does a
   * stream that closes with neither (status 0: the server stopped or the network failed),
   * so a loop `while (!(ended = await api.events(…)))` always ends.
   * @param {string} jobId
   * @param {(name: string, data: any) => void} [onEvent]
   * @param {CallOptions} [options]
   * @returns {Promise<TrainingJob | null>}
   */
  async events(jobId, onEvent, { signal } = {}) {
    const response = await this.request("GET", `/v1/training-jobs/${id(jobId)}/events`, {
      accept: "text/event-stream",
      signal,
    });
    let ended = null;
    let timedOut = false;
    await readEvents(response, (name, text) => {
      let data = text;
      try {
        data = JSON.parse(text);
      } catch {
        // Every event's data is JSON; anything else is passed on as it came.
      }
      if (onEvent) onEvent(name, data);
      if (name === "end") ended = data;
      if (name === "timeout") timedOut = true;
      if (name === "error") {
        const p = data || {};
        throw new ApiError(p.status || 500, p.title || "", p.detail || String(text), { type: p.type, problem: p });
      }
    });
    if (!ended && !timedOut) {
      throw new ApiError(0, "Stream closed", "the event stream closed before the job ended");
    }
    return ended;
  }

  // ---- models ----

  /** @param {ListQuery} [query] @param {CallOptions} [options] @returns {Promise<Page<ModelSummary>>} */
  models(query = {}, { signal } = {}) {
    return this.json("GET", "/v1/models", { query, signal });
  }

  /** @param {string} modelId @param {CallOptions} [options] @returns {Promise<Model>} */
  model(modelId, { signal } = {}) {
    return this.json("GET", `/v1/models/${id(modelId)}`, { signal });
  }

  /**
   * Sets a model's label (1–120 characters); null or "" removes it.
   * @param {string} modelId
   * @param {string | null} name
   * @param {CallOptions} [options]
   * @returns {Promise<Model>}
   */
  renameModel(modelId, name, { signal } = {}) {
    return this.json("PATCH", `/v1/models/${id(modelId)}`, { body: { name: name || null }, signal });
  }

  /** @returns {Promise<void>} */
  async deleteModel(modelId, { signal } = {}) {
    await this.request("DELETE", `/v1/models/${id(modelId)}`, { signal });
  }

  /**
   * Imports a model file (`.hpm`) under a new id.
   * @param {Blob} file
   * @param {CreateOptions} [options]
   * @returns {Promise<Model>}
   */
  importModel(file, options) {
    return this.#create("/v1/models", formOf({ model: file }), options);
  }

  /** The model file (`.hpm`). @returns {Promise<Blob>} */
  async downloadModel(modelId, { signal } = {}) {
    return (await this.request("GET", `/v1/models/${id(modelId)}/file`, { signal })).blob();
  }

  // ---- drawings ----

  /**
   * Draws a view of the model: SVG text (the default), a Drawing (`format: "json"`) or a
   * PNG Blob (`format: "png"`). With `view.camera`, in that camera (the `POST`).
   * @param {string} modelId
   * @param {RenderView} [view]
   * @param {CallOptions} [options]
   * @returns {Promise<string | Drawing | Blob>}
   */
  async render(modelId, view = {}, { signal } = {}) {
    const path = `/v1/models/${id(modelId)}/render`;
    const layers = Array.isArray(view.layers) ? view.layers.join(",") : view.layers;
    const response = view.camera
      ? await this.request("POST", path, { body: { ...view, layers }, signal })
      : await this.request("GET", path, { query: { ...view, layers }, signal });
    return decoded(response, view.format);
  }

  /**
   * Several views of the model in one request: a Turntable (JSON of SVGs, the default) or
   * an animated PNG Blob (`format: "png"`).
   * @param {string} modelId
   * @param {TurntableView} [view]
   * @param {CallOptions} [options]
   * @returns {Promise<Turntable | Blob>}
   */
  async turntable(modelId, view = {}, { signal } = {}) {
    const response = await this.request("GET", `/v1/models/${id(modelId)}/turntable`, { query: view, signal });
    return decoded(response, view.format === "png" ? "png" : "json");
  }

  /**
   * Fits the camera that aligns a mesh with a sketch of it (a few seconds).
   * @param {CameraFitFields} fields
   * @param {CallOptions} [options]
   * @returns {Promise<CameraFit>}
   */
  fitCamera(fields, { signal } = {}) {
    return this.json("POST", "/v1/camera-fits", { body: formOf(fields), signal });
  }

  /**
   * The analytic line drawing of a stored mesh in a camera: SVG text (the default) or a
   * Drawing (`format: "json"`).
   * @param {{mesh_id: string, camera: Camera, format?: "svg" | "json"}} body
   * @param {CallOptions} [options]
   * @returns {Promise<string | Drawing>}
   */
  async contours(body, { signal } = {}) {
    return decoded(await this.request("POST", "/v1/contours", { body, signal }), body.format);
  }
}

// The service's API as the studio calls it: every request carries the token (kept in the
// tab's session storage only), every error becomes an ApiError with the problem+json detail.

const TOKEN_KEY = "hp-api-token";

export function token() {
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

export function setToken(value) {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
}

/** An error answer: HTTP status and the problem's title and detail (RFC 9457). */
export class ApiError extends Error {
  constructor(status, title, detail) {
    super(detail || title || `HTTP ${status}`);
    this.status = status;
    this.title = title;
  }
}

async function problem(response) {
  let title = response.statusText;
  let detail = "";
  try {
    const body = await response.json();
    title = body.title || title;
    detail = body.detail || "";
  } catch {
    // Not problem+json (a proxy's page): the status says enough.
  }
  if (response.status === 401) detail = `${detail} (set the API token at the top right)`.trim();
  return new ApiError(response.status, title, detail || `${response.status} ${title}`);
}

/**
 * `fetch` against the service. `body` is FormData, a Blob, or a plain object (sent as
 * JSON). Resolves to the Response when it is 2xx/304, throws ApiError otherwise.
 */
export async function request(method, path, { body, signal, accept } = {}) {
  const headers = {};
  const t = token();
  if (t) headers.Authorization = `Bearer ${t}`;
  if (accept) headers.Accept = accept;
  let payload = body;
  if (body && !(body instanceof FormData) && !(body instanceof Blob)) {
    headers["Content-Type"] = "application/json";
    payload = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, { method, headers, body: payload, signal });
  } catch (e) {
    if (e.name === "AbortError") throw e;
    throw new ApiError(0, "Network error", `cannot reach the service: ${e.message}`);
  }
  if (!response.ok && response.status !== 304) throw await problem(response);
  return response;
}

export async function json(method, path, options) {
  return (await request(method, path, options)).json();
}

/** A binary answer as an object URL (for <img> and downloads: they cannot send the token). */
export async function objectUrl(method, path, options) {
  const blob = await (await request(method, path, options)).blob();
  return URL.createObjectURL(blob);
}

/**
 * Reads a Server-Sent Events stream (`text/event-stream`) from a fetch Response, calling
 * `onEvent(name, data)` per event until the stream ends or `signal` aborts. The page reads
 * the stream itself rather than through EventSource, which cannot send the token.
 */
export async function readEvents(response, onEvent) {
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += value.replaceAll("\r\n", "\n");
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
}

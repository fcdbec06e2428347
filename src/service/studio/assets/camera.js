// Camera JSON (SPEC §3) as the alignment step edits it: a look-at view (eye, target, up)
// and a perspective projection. Dragging orbits the eye about the target, the wheel moves it
// along the line of sight, roll turns `up` about it, the slider sets the field of view.

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => Math.hypot(a[0], a[1], a[2]);
const unit = (a) => scale(a, 1 / (norm(a) || 1));

/** `v` turned by `angle` radians about the unit `axis` (Rodrigues). */
function rotate(v, axis, angle) {
  const c = Math.cos(angle);
  const s = Math.sin(angle);
  return add(add(scale(v, c), scale(cross(axis, v), s)), scale(axis, dot(axis, v) * (1 - c)));
}

/**
 * A camera in look-at form. A camera given as a view matrix (world → camera, row-major,
 * looking down −z) becomes one, its target at `distance` along the line of sight.
 */
export function lookAt(camera, distance = 3) {
  const view = camera.view || {};
  if (view.eye && view.target) {
    return { ...camera, view: { eye: view.eye, target: view.target, up: view.up || [0, 1, 0] } };
  }
  if (view.matrix) {
    const m = view.matrix;
    const r = [m[0].slice(0, 3), m[1].slice(0, 3), m[2].slice(0, 3)];
    const t = [m[0][3], m[1][3], m[2][3]];
    // eye = −Rᵀ t; forward = −(third row); up = second row.
    const eye = scale(add(add(scale(r[0], t[0]), scale(r[1], t[1])), scale(r[2], t[2])), -1);
    const forward = scale(r[2], -1);
    return { ...camera, view: { eye, target: add(eye, scale(forward, distance)), up: r[1] } };
  }
  throw new Error("the camera has neither eye/target nor a view matrix");
}

/**
 * Orbits the eye about the target: `dAzimuth` about the object's up axis `objectUp` (a
 * turntable; the camera's `up` when not given), `dElevation` about the horizontal axis
 * across the line of sight. Both turn the whole camera rigidly about an axis square to the
 * object's up, so an orbit never changes the roll (`rollAbout`).
 */
export function orbit(camera, dAzimuthRad, dElevationRad, objectUp = null) {
  const { eye, target, up } = camera.view;
  const upUnit = unit(objectUp || up);
  let offset = rotate(sub(eye, target), upUnit, dAzimuthRad);
  let newUp = rotate(up, upUnit, dAzimuthRad);
  const right = horizontal(scale(offset, -1), newUp, upUnit);
  const turned = rotate(offset, right, dElevationRad);
  // Stop short of looking straight along `up`, where the view would flip.
  if (Math.abs(dot(unit(turned), upUnit)) < 0.995) {
    offset = turned;
    newUp = rotate(newUp, right, dElevationRad);
  }
  return { ...camera, view: { eye: add(target, offset), target, up: newUp } };
}

/** The horizontal axis across the line of sight `forward` (the camera's right when level);
 * looking straight along the object's up, the camera's own right. */
function horizontal(forward, cameraUp, objectUp) {
  const level = cross(unit(forward), objectUp);
  return norm(level) > 1e-6 ? unit(level) : unit(cross(unit(forward), cameraUp));
}

/**
 * The roll of `camera` about its line of sight, degrees: the angle from the level
 * orientation (the object's up axis `objectUp` upright in the picture) to the camera's up as
 * the picture shows it, with the sign of `roll` (0 for a camera made by `framing`).
 */
export function rollAbout(camera, objectUp) {
  const forward = unit(sub(camera.view.target, camera.view.eye));
  const right = horizontal(forward, camera.view.up, unit(objectUp));
  const level = cross(right, forward);
  const shown = unit(sub(camera.view.up, scale(forward, dot(camera.view.up, forward))));
  return (Math.atan2(dot(cross(level, shown), forward), dot(shown, level)) * 180) / Math.PI;
}

/** Moves the eye towards (factor < 1) or away from the target. */
export function zoom(camera, factor) {
  const { eye, target, up } = camera.view;
  const offset = scale(sub(eye, target), Math.min(Math.max(factor, 0.2), 5));
  return { ...camera, view: { eye: add(target, offset), target, up } };
}

/** Turns `up` about the line of sight. */
export function roll(camera, dRollRad) {
  const { eye, target, up } = camera.view;
  const axis = unit(sub(target, eye));
  return { ...camera, view: { eye, target, up: rotate(up, axis, dRollRad) } };
}

/** The roll of `camera` relative to `reference` (same line of sight), degrees. */
export function rollDeg(camera, reference) {
  const axis = unit(sub(camera.view.target, camera.view.eye));
  // `up` need not be square to the line of sight: compare what the image shows of it.
  const across = (v) => unit(sub(v, scale(axis, dot(v, axis))));
  const a = across(camera.view.up);
  const b = across(reference.view.up);
  return (Math.atan2(dot(cross(b, a), axis), dot(a, b)) * 180) / Math.PI;
}

/** The camera with a perspective field of view of `fovDeg`. */
export function withFov(camera, fovDeg) {
  const projection = camera.projection && camera.projection.type === "perspective"
    ? { ...camera.projection, fov_y_deg: fovDeg }
    : { type: "perspective", fov_y_deg: fovDeg, near: 0.01, far: 100 };
  return { ...camera, projection };
}

/** The near/far planes widened to keep the object in range wherever the eye went. */
export function withDepthRange(camera, radius) {
  if (!camera.projection || camera.projection.type !== "perspective") return camera;
  const d = norm(sub(camera.view.eye, camera.view.target));
  const near = Math.max(1e-3, (d - 2 * radius) * 0.5);
  return { ...camera, projection: { ...camera.projection, near, far: d + 4 * radius } };
}

/** The unit vector of an up axis as the server names it (`+y`, `-z`, …). */
export function upVector(name) {
  const axis = { x: 0, y: 1, z: 2 }[name[1]];
  const v = [0, 0, 0];
  v[axis] = name[0] === "-" ? -1 : 1;
  return v;
}

/**
 * The camera framing a bounding box for a first look: from above and to the side, the
 * object standing on `up` (the direction (1, 0.75, 1) for a Y-up object).
 */
export function framing(bounds, image, fovDeg = 40, up = [0, 1, 0]) {
  const center = scale(add(bounds.min, bounds.max), 0.5);
  const radius = 0.5 * norm(sub(bounds.max, bounds.min)) || 1;
  const distance = radius / Math.sin(0.85 * ((fovDeg * Math.PI) / 360));
  // Two horizontal directions: the first axis not along `up`, squared to it, and across.
  const other = Math.abs(up[0]) > 0.5 ? [0, 0, 1] : [1, 0, 0];
  const side = unit(sub(other, scale(up, dot(other, up))));
  const front = cross(side, up);
  const eye = add(center, scale(unit(add(add(side, scale(up, 0.75)), front)), distance));
  return withDepthRange(
    { image, view: { eye, target: center, up }, projection: { type: "perspective", fov_y_deg: fovDeg, near: 0.01, far: 100 } },
    radius,
  );
}

/** Bounding box of an OBJ's `v` lines (the page needs the object's size and centre). */
export function objBounds(text) {
  const min = [Infinity, Infinity, Infinity];
  const max = [-Infinity, -Infinity, -Infinity];
  for (const line of text.split("\n")) {
    if (!line.startsWith("v ")) continue;
    const p = line.trim().split(/\s+/).slice(1, 4).map(Number);
    if (p.length < 3 || p.some((x) => !Number.isFinite(x))) continue;
    for (let k = 0; k < 3; k++) {
      min[k] = Math.min(min[k], p[k]);
      max[k] = Math.max(max[k], p[k]);
    }
  }
  return Number.isFinite(min[0]) ? { min, max } : null;
}

export function radiusOf(bounds) {
  return 0.5 * norm(sub(bounds.max, bounds.min));
}

//! The studio in a real browser (issue 14): headless Chromium driven through ChromeDriver
//! (WebDriver, `fantoccini`) against the real server, doing what a person does — the
//! example, fit the camera, drag it, train, watch the progress, turn the model, compare two,
//! download a PNG — and checking what the screenshots show, not only that elements exist.
//!
//! `scripts/browser.sh` installs Debian's `chromium` and `chromium-driver` when missing (the
//! test fails, it is not skipped, when it cannot). Screenshots of every step go to
//! `target/studio-screenshots/`; `HP_UPDATE_SCREENSHOTS=1` also writes the book's copies in
//! `docs/studio/`.

use std::net::TcpListener;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;
use fantoccini::actions::{InputSource, MOUSE_BUTTON_LEFT, MouseActions, PointerAction};
use fantoccini::elements::Element;
use fantoccini::{Client, ClientBuilder, Locator};
use image::{Rgba, RgbaImage};
use serde_json::{Value, json};

type TestResult<T = ()> = Result<T, Box<dyn std::error::Error>>;

/// ChromeDriver and a headless Chromium session of one window size.
struct Browser {
    driver: Child,
    client: Option<Client>,
    _profile: tempfile::TempDir,
}

impl Browser {
    async fn start(width: u32, height: u32) -> TestResult<Browser> {
        let installed = Command::new("bash")
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/browser.sh"))
            .output()?;
        assert!(
            installed.status.success(),
            "scripts/browser.sh could not provide chromium and chromedriver:\n{}",
            String::from_utf8_lossy(&installed.stderr)
        );
        let paths =
            String::from_utf8_lossy(&installed.stdout).lines().last().unwrap_or("").to_string();
        let (chromium, chromedriver) =
            paths.split_once(' ').ok_or("browser.sh printed no paths")?;
        let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        // In a process group of its own, with the browsers it starts: a failing test kills
        // them all (`Drop`), not only the driver.
        let driver = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()?;
        let profile = tempfile::tempdir()?;
        let mut caps = serde_json::Map::new();
        caps.insert("browserName".into(), json!("chrome"));
        // The flags the machine's notes give for a closed network, and no sandbox for root.
        caps.insert(
            "goog:chromeOptions".into(),
            json!({
                "binary": chromium,
                "args": [
                    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                    "--disable-quic", "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", "--hide-scrollbars",
                    format!("--window-size={width},{height}"),
                    format!("--user-data-dir={}", profile.path().display()),
                ],
            }),
        );
        let url = format!("http://127.0.0.1:{port}");
        let started = Instant::now();
        let client = loop {
            let connector = hyper_util::client::legacy::connect::HttpConnector::new();
            match ClientBuilder::new(connector).capabilities(caps.clone()).connect(&url).await {
                Ok(client) => break client,
                Err(e) if started.elapsed() < Duration::from_secs(20) => {
                    let _ = e;
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Err(e) => return Err(format!("no WebDriver session at {url}: {e}").into()),
            }
        };
        // The window's size includes what the browser keeps for itself: make the page's
        // viewport the size asked for.
        let inner =
            client.execute("return [window.innerWidth, window.innerHeight];", vec![]).await?;
        let (iw, ih) =
            (inner[0].as_u64().unwrap_or(0) as u32, inner[1].as_u64().unwrap_or(0) as u32);
        client.set_window_size(2 * width - iw.min(width), 2 * height - ih.min(height)).await?;
        Ok(Browser { driver, client: Some(client), _profile: profile })
    }

    fn client(&self) -> &Client {
        self.client.as_ref().expect("a session until stop")
    }

    /// Ends the session (the browser quits), then the driver and its group (`Drop`).
    async fn stop(mut self) {
        if let Some(client) = self.client.take() {
            let _ = client.close().await;
        }
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let group = format!("-{}", self.driver.id());
        let _ = Command::new("kill").args(["-KILL", "--", &group]).status();
        let _ = self.driver.wait();
    }
}

/// Waits until the JavaScript expression `condition` is truthy, or fails naming it.
async fn until(client: &Client, condition: &str, seconds: u64) -> TestResult {
    let started = Instant::now();
    loop {
        let value = client.execute(&format!("return Boolean({condition});"), vec![]).await?;
        if value == Value::Bool(true) {
            return Ok(());
        }
        if started.elapsed() > Duration::from_secs(seconds) {
            let errors = client
                .execute(
                    "return [...document.querySelectorAll('.error')].map(e => e.id + ': ' + e.textContent)\
                     .filter(t => !t.endsWith(': ')).join('; ');",
                    vec![],
                )
                .await?;
            return Err(format!(
                "after {seconds} s still not `{condition}`; errors shown: {errors}"
            )
            .into());
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn js(client: &Client, script: &str) -> TestResult<Value> {
    Ok(client.execute(script, vec![]).await?)
}

async fn id(client: &Client, id: &str) -> TestResult<Element> {
    Ok(client.find(Locator::Id(id)).await?)
}

fn screenshot_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("target/studio-screenshots")
}

/// Takes a screenshot of the page; keeps it as `name` (and in docs/studio/ when updating).
async fn screenshot(client: &Client, name: &str) -> TestResult<RgbaImage> {
    let png = client.screenshot().await?;
    std::fs::create_dir_all(screenshot_dir())?;
    std::fs::write(screenshot_dir().join(name), &png)?;
    if std::env::var_os("HP_UPDATE_SCREENSHOTS").is_some() {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/studio");
        std::fs::create_dir_all(&docs)?;
        std::fs::write(docs.join(name), &png)?;
    }
    Ok(image::load_from_memory(&png)?.to_rgba8())
}

/// The part of `shot` under element `el` (device pixels are CSS pixels here).
async fn crop(shot: &RgbaImage, el: &Element) -> TestResult<RgbaImage> {
    let (x, y, w, h) = el.rectangle().await?;
    let (x, y) = (x.max(0.0) as u32, y.max(0.0) as u32);
    let w = (w as u32).min(shot.width().saturating_sub(x));
    let h = (h as u32).min(shot.height().saturating_sub(y));
    Ok(image::imageops::crop_imm(shot, x, y, w, h).to_image())
}

fn is_orange(p: &Rgba<u8>) -> bool {
    let [r, g, b, _] = p.0.map(i32::from);
    r > 170 && r - b > 120 && g < r * 3 / 4 && g > 20
}

fn is_dark(p: &Rgba<u8>) -> bool {
    let [r, g, b, _] = p.0.map(i32::from);
    r.max(g).max(b) < 150 && r.max(g).max(b) - r.min(g).min(b) < 30
}

/// Median distance (px) from the overlay's orange pixels to the sketch's dark ones, and the
/// number of orange pixels: how well the analytic contours lie on the sketch (the median,
/// as the artist's lines deviate and some contours have no stroke). A two-pass chamfer
/// distance transform of the dark pixels.
fn overlay_misalignment_px(region: &RgbaImage) -> (f64, usize) {
    let (w, h) = (region.width() as usize, region.height() as usize);
    const FAR: f64 = 1e9;
    let mut d: Vec<f64> = region.pixels().map(|p| if is_dark(p) { 0.0 } else { FAR }).collect();
    let (a, b) = (1.0, std::f64::consts::SQRT_2);
    for y in 0..h {
        for x in 0..w {
            let mut v = d[y * w + x];
            if x > 0 {
                v = v.min(d[y * w + x - 1] + a);
            }
            if y > 0 {
                v = v.min(d[(y - 1) * w + x] + a);
                if x > 0 {
                    v = v.min(d[(y - 1) * w + x - 1] + b);
                }
                if x + 1 < w {
                    v = v.min(d[(y - 1) * w + x + 1] + b);
                }
            }
            d[y * w + x] = v;
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let mut v = d[y * w + x];
            if x + 1 < w {
                v = v.min(d[y * w + x + 1] + a);
            }
            if y + 1 < h {
                v = v.min(d[(y + 1) * w + x] + a);
                if x + 1 < w {
                    v = v.min(d[(y + 1) * w + x + 1] + b);
                }
                if x > 0 {
                    v = v.min(d[(y + 1) * w + x - 1] + b);
                }
            }
            d[y * w + x] = v;
        }
    }
    let mut orange: Vec<f64> =
        region.pixels().enumerate().filter(|(_, p)| is_orange(p)).map(|(i, _)| d[i]).collect();
    orange.sort_by(f64::total_cmp);
    let n = orange.len();
    (orange.get(n / 2).copied().unwrap_or(f64::INFINITY), n)
}

/// Share of pixels that differ between two same-sized images.
fn changed_share(a: &RgbaImage, b: &RgbaImage) -> f64 {
    if a.dimensions() != b.dimensions() {
        return 1.0;
    }
    let changed = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    changed as f64 / (a.width() * a.height()).max(1) as f64
}

/// The camera in use, as the page exports it (its JSON text box).
async fn exported_camera(client: &Client) -> TestResult<Value> {
    let text = js(client, "return document.getElementById('camera-json').value;").await?;
    Ok(serde_json::from_str(text.as_str().unwrap_or(""))?)
}

fn vector(v: &Value) -> [f64; 3] {
    let k = |i: usize| v[i].as_f64().unwrap_or(f64::NAN);
    [k(0), k(1), k(2)]
}

/// A look-at camera's roll about its line of sight, degrees, from the level orientation of an
/// object standing on `+y` (its up upright in the picture): computed here, not by the page.
fn roll_about_y(camera: &Value) -> f64 {
    use glam::DVec3;
    let view = &camera["view"];
    let (eye, target, up) = (vector(&view["eye"]), vector(&view["target"]), vector(&view["up"]));
    let forward = (DVec3::from(target) - DVec3::from(eye)).normalize();
    let right = forward.cross(DVec3::Y).normalize();
    let level = right.cross(forward);
    let up = DVec3::from(up);
    let shown = (up - forward * up.dot(forward)).normalize();
    level.cross(shown).dot(forward).atan2(shown.dot(level)).to_degrees()
}

/// Clicks `button`, waits for the overlay of the camera it makes, and returns that camera.
async fn camera_after_click(client: &Client, button: &str) -> TestResult<Value> {
    let before = src(client, "contours-image").await?;
    id(client, button).await?.click().await?;
    new_src(client, "contours-image", &before).await?;
    exported_camera(client).await
}

/// Types `text` into the camera JSON box.
async fn type_camera_json(client: &Client, text: &str) -> TestResult {
    client
        .execute("document.getElementById('camera-json').value = arguments[0];", vec![json!(text)])
        .await?;
    Ok(())
}

/// The largest difference between two cameras' numbers (eye, target, up, field of view).
fn camera_gap(a: &Value, b: &Value) -> f64 {
    let mut gap = 0.0f64;
    for key in ["eye", "target", "up"] {
        let (p, q) = (vector(&a["view"][key]), vector(&b["view"][key]));
        gap = gap.max((0..3).map(|i| (p[i] - q[i]).abs()).fold(0.0, f64::max));
    }
    let fov = |c: &Value| c["projection"]["fov_y_deg"].as_f64().unwrap_or(f64::NAN);
    gap.max((fov(a) - fov(b)).abs())
}

/// The text of element `id`.
async fn text(client: &Client, element: &str) -> TestResult<String> {
    Ok(id(client, element).await?.text().await?)
}

/// Presses `key` `times` times in element `el` (a slider).
async fn press(el: &Element, key: fantoccini::key::Key, times: usize) -> TestResult {
    let text: String = std::iter::repeat_n(char::from(key), times).collect();
    el.send_keys(&text).await?;
    Ok(())
}

/// The `src` of an image once it changed from `before` (the page swaps in a new blob URL
/// when a render arrives).
async fn new_src(client: &Client, image_id: &str, before: &str) -> TestResult<String> {
    until(
        client,
        &format!(
            "document.getElementById('{image_id}').src.startsWith('blob:') && \
             document.getElementById('{image_id}').src !== '{before}' && \
             document.getElementById('{image_id}').complete"
        ),
        30,
    )
    .await?;
    Ok(id(client, image_id).await?.attr("src").await?.unwrap_or_default())
}

async fn src(client: &Client, image_id: &str) -> TestResult<String> {
    Ok(id(client, image_id).await?.attr("src").await?.unwrap_or_default())
}

/// A second quick model of the example through the API (for the comparison): another seed.
fn train_second_model(server: &Server, mesh_id: &str) -> String {
    let sketch =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sketch.svg")).unwrap();
    let camera =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/camera.json")).unwrap();
    let form = reqwest::blocking::multipart::Form::new()
        .text("mesh_id", mesh_id.to_string())
        .part("sketch", part(sketch, "sketch.svg"))
        .part("camera", part(camera, "camera.json"))
        .text(
            "config",
            r#"{"seed": 7, "initial": {"iterations": 300}, "augmentation": {"enabled": false}}"#,
        );
    let job = json(client().post(server.url("/v1/training-jobs")).multipart(form).send().unwrap());
    let id = job["id"].as_str().unwrap().to_string();
    let done = wait_job(server, &id, Duration::from_secs(120), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    done["model_id"].as_str().unwrap().to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_person_trains_turns_compares_and_downloads_in_the_studio() -> TestResult {
    let data = temp_dir("studio-browser");
    let server = Server::start(data.path(), &[]);
    let browser = Browser::start(1280, 800).await?;
    let c = browser.client();
    c.goto(&server.url("/")).await?;
    until(c, "document.body.dataset.ready === 'true'", 20).await?;

    // Every control has a label a screen reader reads.
    let unlabelled = js(
        c,
        "return [...document.querySelectorAll('input, select')].filter(e => !e.labels.length \
         && !e.getAttribute('aria-label')).map(e => e.id);",
    )
    .await?;
    assert_eq!(unlabelled, json!([]), "inputs without a label");

    // 1. The example: mesh uploaded, sketch shown at its size, a first camera drawn over it.
    id(c, "use-example").await?.click().await?;
    until(c, "!document.getElementById('step-camera').disabled", 30).await?;
    new_src(c, "contours-image", "").await?;
    let canvas = id(c, "align-canvas").await?;
    let (_, _, w, h) = canvas.rectangle().await?;
    assert!((w / h - 1024.0 / 768.0).abs() < 0.02, "the stage has the sketch's aspect: {w}×{h}");
    let framed = crop(&screenshot(c, "01-example.png").await?, &canvas).await?;
    let (framed_px, _) = overlay_misalignment_px(&framed);
    // Never aligned: Train says it fits the camera first, rather than sending the framing.
    let note = text(c, "train-camera-note").await?;
    assert!(note.contains("never aligned"), "Train's note before any fit: {note}");
    let button = text(c, "train").await?;
    assert!(button.contains("fitting the camera first"), "Train's label: {button}");
    // The page's own camera-fit answer, kept to check what the page says of it.
    js(
        c,
        "const f = window.fetch; window.fetch = async (...a) => { const r = await f(...a); \
         if (String(a[0]).includes('/v1/camera-fits')) r.clone().json().then(j => { window.fitAnswer = j; }); \
         return r; };",
    )
    .await?;

    // 2. Fit: the contours land on the sketch's lines — half their pixels within 5 px of one
    // (the synthetic artist's own lines stray by ~8 px from exact perspective at this
    // display size), and at least 3 times closer than the first framing's.
    let before_fit = src(c, "contours-image").await?;
    id(c, "fit-camera").await?.click().await?;
    until(c, "document.querySelectorAll('#fit-alternatives button').length > 0", 60).await?;
    new_src(c, "contours-image", &before_fit).await?;
    // The fit's numbers stay on the page (issue 25): its confidence in words and how well the
    // sketch determines the field of view.
    let summary = text(c, "fit-summary").await?;
    assert!(summary.contains("fits as well from"), "the fit's summary: {summary}");
    // Its verdict in words, with the residual and the confidence the API answered.
    until(c, "window.fitAnswer", 10).await?;
    let answer = js(c, "return window.fitAnswer;").await?;
    let (residual, confidence) = (
        answer["residual"].as_f64().unwrap_or(f64::NAN),
        answer["confidence"].as_f64().unwrap_or(f64::NAN),
    );
    let verdict = text(c, "fit-verdict").await?;
    let words = if confidence >= 0.7 { "Fit: good." } else { "Fit: doubtful" };
    assert!(verdict.starts_with(words), "confidence {confidence}: {verdict}");
    assert!(
        verdict.contains(&format!("Confidence {confidence:.2}"))
            && verdict.contains(&format!("residual {:.2}% of the diagonal", residual * 100.0))
            && verdict.contains(" px: the contours lie "),
        "the fit's residual and confidence ({residual}, {confidence}): {verdict}"
    );
    let note = text(c, "train-camera-note").await?;
    assert!(
        note.starts_with("Trains in the fit's best camera"),
        "Train's note after the fit: {note}"
    );
    assert_eq!(text(c, "train").await?, "Train");
    let fitted_camera = exported_camera(c).await?;
    let fitted = crop(&screenshot(c, "02-fitted.png").await?, &canvas).await?;
    let (fitted_px, orange) = overlay_misalignment_px(&fitted);
    assert!(orange > 500, "the overlay draws the contours ({orange} orange pixels)");
    assert!(
        fitted_px <= 5.0 && 3.0 * fitted_px < framed_px,
        "after fitting the contours lie on the sketch: {fitted_px:.2} px from its lines (framed: {framed_px:.2})"
    );

    // The roll slider turns the picture by 20° (a gesture of its own), so that an orbit that
    // rolled the camera would show below.
    let before_roll = src(c, "contours-image").await?;
    js(c, "const r = document.getElementById('roll'); r.value = '20'; r.dispatchEvent(new Event('input'));").await?;
    new_src(c, "contours-image", &before_roll).await?;
    tokio::time::sleep(Duration::from_millis(700)).await;
    let rolled_camera = exported_camera(c).await?;
    let roll_set = roll_about_y(&rolled_camera);
    assert!((roll_set - 20.0).abs() < 1e-6, "the roll slider rolls: {roll_set}°");

    // Dragging orbits the camera: the overlay moves off the sketch, live.
    let before_drag = src(c, "contours-image").await?;
    let drag = MouseActions::new("mouse".into())
        .then(PointerAction::MoveToElement {
            element: canvas.clone(),
            duration: None,
            x: 0.0,
            y: 0.0,
        })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::MoveBy { duration: Some(Duration::from_millis(400)), x: 60.0, y: 0.0 })
        .then(PointerAction::MoveBy {
            duration: Some(Duration::from_millis(400)),
            x: 60.0,
            y: 20.0,
        })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    c.perform_actions(drag).await?;
    new_src(c, "contours-image", &before_drag).await?;
    tokio::time::sleep(Duration::from_millis(600)).await; // the last position's drawing
    let dragged = crop(&screenshot(c, "03-dragged.png").await?, &canvas).await?;
    let (dragged_px, _) = overlay_misalignment_px(&dragged);
    assert!(
        dragged_px > 2.0 * fitted_px + 1.0,
        "the drag moved the contours: {dragged_px:.2} px (fitted {fitted_px:.2})"
    );
    // A pure orbit leaves the roll alone (the camera as exported, the roll computed here).
    let dragged_camera = exported_camera(c).await?;
    assert!(camera_gap(&rolled_camera, &dragged_camera) > 0.05, "the drag moved the camera");
    let roll_dragged = roll_about_y(&dragged_camera);
    assert!(
        (roll_set - roll_dragged).abs() < 0.01,
        "an orbit keeps the roll: {roll_set:.4}° before, {roll_dragged:.4}° after"
    );
    let shown = text(c, "roll-value").await?;
    assert_eq!(shown, "20.0°", "the slider still shows the roll");
    let note = text(c, "train-camera-note").await?;
    assert!(note.contains("adjusted by hand"), "{note}");

    // Undo: the drag was one gesture, one step back is the rolled camera, two the fitted one.
    let undone = camera_after_click(c, "camera-undo").await?;
    assert!(camera_gap(&undone, &rolled_camera) < 1e-9, "undo: {undone} vs {rolled_camera}");
    let undone = camera_after_click(c, "camera-undo").await?;
    assert!(camera_gap(&undone, &fitted_camera) < 1e-9, "undo: {undone} vs {fitted_camera}");
    let roll_fitted = roll_about_y(&fitted_camera);
    // Keys orbit and zoom; Reset comes back to the fit.
    let before_keys = src(c, "contours-image").await?;
    press(&canvas, fantoccini::key::Key::Left, 3).await?;
    canvas.send_keys("++").await?;
    new_src(c, "contours-image", &before_keys).await?;
    tokio::time::sleep(Duration::from_millis(700)).await;
    let keyed = exported_camera(c).await?;
    assert!(camera_gap(&keyed, &fitted_camera) > 0.01, "the keys moved the camera");
    assert!((roll_about_y(&keyed) - roll_fitted).abs() < 0.01, "nor do the keys roll it");
    let keyed_json = js(c, "return document.getElementById('camera-json').value;").await?;
    let keyed_json = keyed_json.as_str().unwrap_or("").to_string();
    let reset = camera_after_click(c, "camera-reset").await?;
    assert!(camera_gap(&reset, &fitted_camera) < 1e-9, "reset: the fitted camera");
    // Export → import: the exported JSON, given back, is the camera in use again.
    js(c, "document.getElementById('camera-json-box').open = true;").await?;
    type_camera_json(c, &keyed_json).await?;
    let imported = camera_after_click(c, "camera-apply").await?;
    assert!(camera_gap(&imported, &keyed) < 1e-9, "import: {imported} vs {keyed}");
    let state = text(c, "camera-state").await?;
    assert!(state.contains("imported"), "the camera in use says where it came from: {state}");
    screenshot(c, "03b-camera-json.png").await?;
    // A camera the API refuses is named, and the camera in use stays.
    type_camera_json(c, &keyed_json.replace("\"perspective\"", "\"fisheye\"")).await?;
    id(c, "camera-apply").await?.click().await?;
    until(c, "document.getElementById('camera-error').textContent.includes('projection')", 10)
        .await?;
    assert!(
        camera_gap(&exported_camera(c).await?, &keyed) < 1e-9,
        "a refused import changes nothing"
    );
    js(c, "document.getElementById('camera-json-box').open = false;").await?;
    // Back to the fitted camera for training.
    let back = camera_after_click(c, "camera-reset").await?;
    assert!(camera_gap(&back, &fitted_camera) < 1e-9, "reset again");

    // 3. Train (300 iterations, then augmentation rounds that are skipped: their rotated views
    // agree within the whole diagonal), watching the progress the server pushes.
    js(
        c,
        "const s = document.getElementById('train-config'); s.value = 'custom'; \
         s.dispatchEvent(new Event('change')); document.getElementById('train-config-json').value = \
         JSON.stringify({ initial: { iterations: 300 }, augmentation: { enabled: true, skip_below_norm: 1 } });",
    )
    .await?;
    id(c, "model-name").await?.send_keys("browser test").await?;
    id(c, "train").await?.click().await?;
    let started = Instant::now();
    let mut seen: Vec<f64> = Vec::new();
    let mut shot_mid = false;
    loop {
        let state = js(
            c,
            "return [Number(document.getElementById('training-progress').value), \
             document.getElementById('training-stage').textContent, \
             Boolean(document.getElementById('open-model'))];",
        )
        .await?;
        let progress = state[0].as_f64().unwrap_or(0.0);
        if seen.last() != Some(&progress) {
            seen.push(progress);
        }
        if !shot_mid && progress > 0.3 && progress < 0.95 {
            js(c, "document.getElementById('training').scrollIntoView({ block: 'end' });").await?;
            screenshot(c, "04-training.png").await?;
            shot_mid = true;
        }
        if state[2] == Value::Bool(true) {
            break;
        }
        let error = id(c, "train-error").await?.text().await?;
        assert!(error.is_empty(), "training failed in the page: {error}");
        assert!(started.elapsed() < Duration::from_secs(180), "training did not end: {state}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(seen.windows(2).all(|w| w[1] >= w[0]), "progress only grows: {seen:?}");
    assert!(
        seen.iter().filter(|p| **p > 0.0 && **p < 1.0).count() >= 3,
        "progress arrived while it ran: {seen:?}"
    );
    let coloured = js(
        c,
        "const k = document.getElementById('loss-chart'); const d = k.getContext('2d')\
         .getImageData(0, 0, k.width, k.height).data; let n = 0; for (let i = 0; i < d.length; i += 4) \
         { if (d[i + 3] > 0 && (d[i] !== d[i + 1] || d[i + 1] !== d[i + 2])) n++; } return n;",
    )
    .await?;
    assert!(
        coloured.as_u64().unwrap_or(0) > 200,
        "the loss terms are plotted: {coloured} coloured pixels"
    );
    if !shot_mid {
        screenshot(c, "04-training.png").await?;
    }
    // The y axis's labels stand apart (a wide range labels every few decades).
    let labels =
        js(c, "return JSON.parse(document.getElementById('loss-chart').dataset.yLabels || '[]');")
            .await?;
    let ys: Vec<f64> =
        labels.as_array().into_iter().flatten().filter_map(|l| l["y"].as_f64()).collect();
    assert!(ys.len() >= 2, "the loss axis is labelled: {labels}");
    assert!(
        ys.windows(2).all(|w| (w[1] - w[0]).abs() >= 14.0),
        "y labels at least one line of 11 px text apart: {labels}"
    );
    // The model's verdict next to the result: its alignment ratio (as the API has it), with
    // its meaning; the skipped rounds say so.
    until(c, "!document.getElementById('training-result').hidden", 20).await?;
    let model = tokio::task::block_in_place(|| get_json(&server, "/v1/models"))["items"][0].clone();
    let ratio = model["metrics"]["training_view"]["alignment_ratio"]
        .as_f64()
        .ok_or("no alignment ratio")?;
    let result = text(c, "result-verdict").await?;
    assert!(
        result.contains(&format!("Alignment ratio {ratio:.3}"))
            && result.contains("than plain perspective"),
        "the result's alignment ratio {ratio}: {result}"
    );
    let rounds = model["metrics"]["augmentation"].as_array().cloned().unwrap_or_default();
    assert!(
        !rounds.is_empty() && rounds.iter().all(|r| r["trained"] == json!(false)),
        "{rounds:?}"
    );
    let stages = text(c, "training-stages").await?;
    for round in &rounds {
        let line = format!(
            "{}: skipped: its rotated views already agree",
            round["stage"].as_str().unwrap_or("?")
        );
        assert!(stages.contains(&line), "the stages say `{line}`: {stages}");
    }
    js(c, "document.getElementById('training-result').scrollIntoView({ block: 'end' });").await?;
    screenshot(c, "04b-trained.png").await?;

    // 4. Explore the model: it has its name; the slider redraws the drawing.
    id(c, "open-model").await?.click().await?;
    until(c, "!document.getElementById('explore').hidden", 20).await?;
    new_src(c, "explore-image", "").await?;
    assert_eq!(id(c, "explore-title").await?.text().await?, "browser test");
    // The alignment ratio in the list and in the detail.
    let listed = c.find(Locator::Css(".model .alignment")).await?.text().await?;
    assert!(listed.contains(&format!("alignment ratio {ratio:.3}")), "the list: {listed}");
    let detail = text(c, "model-quality").await?;
    assert!(
        detail.contains(&format!("Alignment ratio {ratio:.3}: the model draws")),
        "the detail: {detail}"
    );
    let image = id(c, "explore-image").await?;
    let straight = crop(&screenshot(c, "05-model.png").await?, &image).await?;
    let before = src(c, "explore-image").await?;
    press(&id(c, "azimuth").await?, fantoccini::key::Key::Right, 35).await?;
    new_src(c, "explore-image", &before).await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let turned = crop(&screenshot(c, "06-turned.png").await?, &image).await?;
    assert_eq!(js(c, "return document.getElementById('azimuth').value;").await?, json!("35"));
    let share = changed_share(&straight, &turned);
    assert!(
        share > 0.01,
        "turning by 35° redraws the drawing ({:.3} of its pixels changed)",
        share
    );

    // The turntable plays: frames of a whole turn cycle in the picture until paused.
    id(c, "turntable-play").await?.click().await?;
    until(c, "document.getElementById('turntable-status').textContent.startsWith('azimuth')", 60)
        .await?;
    let mut frames = std::collections::BTreeSet::new();
    let mut shots = Vec::new();
    let watching = Instant::now();
    while watching.elapsed() < Duration::from_millis(1600) {
        frames.insert(src(c, "explore-image").await?);
        if shots.len() < 2
            && watching.elapsed() > Duration::from_millis(500 * (shots.len() as u64 + 1))
        {
            shots.push(crop(&screenshot(c, "06b-turntable.png").await?, &image).await?);
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(frames.len() >= 5, "the turntable's frames cycle: {} seen", frames.len());
    assert!(
        shots.len() == 2 && changed_share(&shots[0], &shots[1]) > 0.01,
        "and the picture turns"
    );
    let status = text(c, "turntable-status").await?;
    assert!(status.contains("of 24"), "a whole turn every 15°: {status}");
    id(c, "turntable-play").await?.click().await?;
    until(
        c,
        "document.getElementById('turntable-play').getAttribute('aria-pressed') === 'false'",
        5,
    )
    .await?;
    // Paused, the slider's view comes back and stays.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let paused = src(c, "explore-image").await?;
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert_eq!(paused, src(c, "explore-image").await?, "paused, the picture stays");

    // 5. Compare with a second model: one slider drives both sides.
    let second = tokio::task::block_in_place(|| {
        let mesh_id =
            get_json(&server, "/v1/models")["items"][0]["mesh_id"].as_str().map(String::from);
        train_second_model(&server, &mesh_id.expect("the first model's mesh"))
    });
    c.goto(&server.url("/#compare")).await?;
    until(c, "document.querySelectorAll('#compare-b option').length >= 2", 20).await?;
    let first_pair = new_src(c, "compare-image-b", "").await?;
    js(
        c,
        &format!(
            "const [a, b] = ['compare-a', 'compare-b'].map(i => document.getElementById(i)); \
             a.value = [...a.options].map(o => o.value).find(v => v !== '{second}'); \
             b.value = '{second}'; b.dispatchEvent(new Event('change'));"
        ),
    )
    .await?;
    until(
        c,
        "document.getElementById('compare-a').value !== document.getElementById('compare-b').value",
        5,
    )
    .await?;
    new_src(c, "compare-image-b", &first_pair).await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (a, b) = (id(c, "compare-image-a").await?, id(c, "compare-image-b").await?);
    let shot = screenshot(c, "07-compare.png").await?;
    let (a0, b0) = (crop(&shot, &a).await?, crop(&shot, &b).await?);
    assert!(changed_share(&a0, &b0) > 0.001, "two models draw the same view differently");
    let (sa, sb) = (src(c, "compare-image-a").await?, src(c, "compare-image-b").await?);
    press(&id(c, "compare-azimuth").await?, fantoccini::key::Key::Left, 30).await?;
    new_src(c, "compare-image-a", &sa).await?;
    new_src(c, "compare-image-b", &sb).await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let shot = screenshot(c, "08-compare-turned.png").await?;
    assert!(changed_share(&a0, &crop(&shot, &a).await?) > 0.01, "the slider turned the left model");
    assert!(changed_share(&b0, &crop(&shot, &b).await?) > 0.01, "and the right one");
    // Layers: the analytic drawing (orange) joins both sides.
    let (sa, sb) = (src(c, "compare-image-a").await?, src(c, "compare-image-b").await?);
    js(
        c,
        "const k = document.querySelector('input[name=compare-layer][value=analytic]'); k.checked = true; \
         k.dispatchEvent(new Event('change'));",
    )
    .await?;
    new_src(c, "compare-image-a", &sa).await?;
    new_src(c, "compare-image-b", &sb).await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let shot = screenshot(c, "08b-compare-layers.png").await?;
    for side in [&a, &b] {
        let orange = crop(&shot, side).await?.pixels().filter(|p| is_orange(p)).count();
        assert!(orange > 200, "the analytic layer is drawn on each side: {orange} orange pixels");
    }
    // Overlay: the two models over each other, left blue, right red.
    js(
        c,
        "const s = document.getElementById('compare-mode'); s.value = 'overlay'; \
         s.dispatchEvent(new Event('change'));",
    )
    .await?;
    until(c, "!document.getElementById('compare-overlay').hidden", 10).await?;
    new_src(c, "compare-overlay-b", "").await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let overlay = id(c, "compare-overlay").await?;
    let shot = crop(&screenshot(c, "07b-overlay.png").await?, &overlay).await?;
    let count = |f: fn(&Rgba<u8>) -> bool| shot.pixels().filter(|p| f(p)).count();
    let blue = count(|p| {
        let [r, g, b, _] = p.0.map(i32::from);
        b > 150 && b - r > 80 && b - g > 30
    });
    let red = count(|p| {
        let [r, g, b, _] = p.0.map(i32::from);
        r > 150 && r - g > 90 && r - b > 90 && g < 90
    });
    assert!(
        blue > 200 && red > 200,
        "both models drawn over each other: {blue} blue, {red} red pixels"
    );
    assert!(
        id(c, "compare-pair").await?.prop("hidden").await?.as_deref() == Some("true"),
        "the overlay replaces the pair"
    );

    // 6. Download the view as PNG: a real picture of the drawing.
    c.goto(&server.url("/#models")).await?;
    until(c, "document.querySelectorAll('.model').length >= 2", 20).await?;
    c.find(Locator::Css(".model")).await?.click().await?;
    new_src(c, "explore-image", "").await?;
    id(c, "download-png").await?.click().await?;
    until(c, "document.getElementById('download-link').download.endsWith('.png')", 20).await?;
    // The page's CSP lets it show blob: pictures, not fetch them: decode it as an image and
    // read its pixels back (the service tests check the PNG bytes themselves).
    let picture = c
        .execute_async(
            "const done = arguments[arguments.length - 1]; const img = new Image(); \
             img.onload = () => { const k = document.createElement('canvas'); \
             [k.width, k.height] = [img.naturalWidth, img.naturalHeight]; const g = k.getContext('2d'); \
             g.drawImage(img, 0, 0); const d = g.getImageData(0, 0, k.width, k.height).data; let dark = 0; \
             for (let i = 0; i < d.length; i += 4) if (d[i] < 100 && d[i + 1] < 100 && d[i + 2] < 100) dark++; \
             done({ width: k.width, height: k.height, dark }); }; \
             img.onerror = () => done('not a picture'); img.src = document.getElementById('download-link').href;",
            vec![],
        )
        .await?;
    assert!(picture["width"].as_u64().unwrap_or(0) >= 512, "a full-size picture: {picture}");
    assert!(picture["dark"].as_u64().unwrap_or(0) > 1000, "the PNG shows the drawing: {picture}");

    browser.stop().await;
    server.assert_healthy("the browser session");
    Ok(())
}

/// A narrow window stacks the page without a horizontal scroll bar; behind `--api-token` the
/// page asks for the token next to the list it could not load, then works with it, and a
/// running job is cancelled from the page.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_studio_fits_a_narrow_window_and_works_behind_a_token() -> TestResult {
    let data = temp_dir("studio-token");
    let server = Server::start(data.path(), &["--api-token", "s3cret-token"]);
    let browser = Browser::start(420, 900).await?;
    let c = browser.client();
    c.goto(&server.url("/")).await?;
    until(c, "document.body.dataset.ready === 'true'", 20).await?;
    // The page's camera arithmetic, in the page's own module: four quarter orbits come back,
    // an orbit keeps the distance to the target, roll and zoom do what they say.
    let checks = c
        .execute_async(
            "const done = arguments[arguments.length - 1]; import('/studio/camera.js').then(m => { \
             const c0 = { image: { width: 100, height: 100 }, view: { eye: [3, 1, 2], \
             target: [0, 0.5, 0], up: [0, 1, 0] }, projection: { type: 'perspective', \
             fov_y_deg: 40 } }; let c = c0; for (let i = 0; i < 4; i++) c = m.orbit(c, Math.PI / 2, 0); \
             const gap = (p, q) => Math.hypot(...p.map((v, k) => v - q[k])); \
             const d = (q) => gap(q.view.eye, q.view.target); \
             done({ back: gap(c.view.eye, c0.view.eye), kept: Math.abs(d(m.orbit(c0, 0.3, 0.2)) - d(c0)), \
             rolled: m.rollDeg(m.roll(c0, 0.25), c0), zoomed: d(m.zoom(c0, 0.5)) / d(c0), \
             bounds: m.objBounds('v 0 0 0\\nv 1 2 3\\nvt 9 9\\nf 1 2 1'), \
             zUp: m.framing({ min: [0, 0, 0], max: [1, 1, 1] }, c0.image, 40, m.upVector('+z')), \
             height: m.orbit(c0, 0.7, 0, [0, 0, 1]).view.eye[2] - c0.view.eye[2] }); \
             }).catch(e => done(String(e)));",
            vec![],
        )
        .await?;
    let number = |k: &str| checks[k].as_f64().unwrap_or(f64::NAN);
    assert!(number("back") < 1e-9, "four quarter orbits: {checks}");
    assert!(number("kept") < 1e-9, "an orbit keeps the distance: {checks}");
    assert!((number("rolled") - 0.25f64.to_degrees()).abs() < 1e-6, "roll: {checks}");
    assert!((number("zoomed") - 0.5).abs() < 1e-9, "zoom: {checks}");
    assert_eq!(checks["bounds"], json!({"min": [0, 0, 0], "max": [1, 2, 3]}), "OBJ bounds");
    // A Z-up mesh is framed standing on +z, seen from above, and turns about +z.
    assert_eq!(checks["zUp"]["view"]["up"], json!([0, 0, 1]), "{checks}");
    let above = checks["zUp"]["view"]["eye"][2].as_f64().unwrap_or(f64::NAN);
    assert!(above > 0.5, "a Z-up mesh is seen from above: {checks}");
    assert!(number("height").abs() < 1e-9, "a turn about +z keeps the eye's height: {checks}");

    let overflow =
        js(c, "return document.documentElement.scrollWidth - window.innerWidth;").await?;
    let wide = js(
        c,
        "return [...document.querySelectorAll('body *')].filter(e => e.getBoundingClientRect().right \
         > window.innerWidth + 0.5).map(e => e.tagName + '#' + e.id + '.' + e.className).slice(0, 8);",
    )
    .await?;
    assert!(
        overflow.as_i64().unwrap_or(1) <= 0,
        "no horizontal scrolling at 420 px: {overflow}; {wide}"
    );
    screenshot(c, "09-narrow.png").await?;

    c.goto(&server.url("/#models")).await?;
    until(c, "document.getElementById('models-error').textContent.includes('token')", 20).await?;
    let token = id(c, "token").await?;
    token.send_keys("s3cret-token\t").await?;
    until(
        c,
        "document.getElementById('models-error').textContent === '' && \
              document.getElementById('model-list').textContent.includes('No models yet')",
        20,
    )
    .await?;
    let stored = js(c, "return sessionStorage.getItem('hp-api-token');").await?;
    assert_eq!(stored, json!("s3cret-token"), "the token stays in the tab's session storage");

    // Standing a mesh upright: spot uploaded as Z-up from the page keeps that up axis.
    js(
        c,
        "const s = document.getElementById('mesh-up'); s.value = '+z'; \
         s.dispatchEvent(new Event('change'));",
    )
    .await?;
    let spot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/meshes/spot.obj");
    let spot = std::fs::canonicalize(spot)?;
    id(c, "mesh-file").await?.send_keys(&spot.display().to_string()).await?;
    let stored = c
        .execute_async(
            "const done = arguments[arguments.length - 1]; const poll = () => \
             fetch('/v1/meshes', { headers: { Authorization: 'Bearer s3cret-token' } }) \
             .then(r => r.json()).then(p => { const m = p.items.find(i => i.up_axis === '+z'); \
             if (m) done(m); else setTimeout(poll, 200); }).catch(e => done(String(e))); poll();",
            vec![],
        )
        .await?;
    assert_eq!(stored["up_axis"], json!("+z"), "{stored}");
    let mesh_error = id(c, "mesh-error").await?.text().await?;
    assert!(mesh_error.is_empty(), "{mesh_error}");

    // The wrong mesh: the example's sketch (of the README's scene) fitted to spot. The fit
    // says the drawing does not match, and the server's warning stands next to it.
    c.goto(&server.url("/#new")).await?;
    let sketch = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/sketch.svg");
    id(c, "sketch-file").await?.send_keys(&sketch.display().to_string()).await?;
    until(c, "!document.getElementById('step-camera').disabled", 30).await?;
    let status = text(c, "inputs-status").await?;
    assert!(status.contains("spot.obj") && status.contains("standing on +z"), "{status}");
    id(c, "fit-camera").await?.click().await?;
    until(c, "!document.getElementById('fit-verdict').hidden", 90).await?;
    let verdict = text(c, "fit-verdict").await?;
    assert!(verdict.starts_with("Fit: the drawing does not match this mesh."), "{verdict}");
    assert!(verdict.contains("the contours miss the strokes"), "{verdict}");
    let warning = js(
        c,
        "const w = document.querySelector('#fit-warnings li[data-code=low_fit_confidence]'); \
         return w ? w.textContent : null;",
    )
    .await?;
    assert!(
        warning.as_str().is_some_and(|w| w.contains("does not match this mesh")),
        "the low-confidence warning next to the fit: {warning}"
    );
    let verdict_box = id(c, "fit-verdict").await?.rectangle().await?;
    let warnings_box = id(c, "fit-warnings").await?.rectangle().await?;
    assert!(
        warnings_box.1 >= verdict_box.1 && warnings_box.1 - verdict_box.1 < 200.0,
        "the warnings stand under the verdict: {verdict_box:?}, {warnings_box:?}"
    );
    js(c, "document.getElementById('fit-verdict').scrollIntoView({ block: 'start' });").await?;
    screenshot(c, "10-mismatch.png").await?;

    // A default-schedule job, cancelled from the page while it runs.
    c.goto(&server.url("/#new")).await?;
    id(c, "use-example").await?.click().await?;
    until(c, "!document.getElementById('step-train').disabled", 30).await?;
    js(
        c,
        "const s = document.getElementById('train-config'); s.value = 'default'; \
         s.dispatchEvent(new Event('change'));",
    )
    .await?;
    id(c, "train").await?.click().await?;
    until(c, "Number(document.getElementById('training-progress').value) > 0", 60).await?;
    id(c, "cancel-training").await?.click().await?;
    until(c, "document.getElementById('training-stage').textContent === 'Training cancelled.'", 30)
        .await?;
    assert!(
        id(c, "train").await?.prop("disabled").await?.is_none_or(|d| d != "true"),
        "train again"
    );
    browser.stop().await;
    Ok(())
}

/// A person starts a named training, reloads the page while it runs, and finds the job (with
/// its name) listed, followed again and cancellable; a truncated PNG sketch is refused when it
/// is loaded, not when training starts.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_training_job_survives_a_reload_with_its_name() -> TestResult {
    let data = temp_dir("studio-reload");
    let server = Server::start(data.path(), &[]);
    let browser = Browser::start(1280, 800).await?;
    let c = browser.client();
    c.goto(&server.url("/")).await?;
    until(c, "document.body.dataset.ready === 'true'", 20).await?;
    until(c, "document.getElementById('job-list').textContent.includes('No training jobs')", 10)
        .await?;

    // A PNG cut short is refused at once, naming the problem.
    let mut png = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut png, 64, 64);
        encoder.set_color(png::ColorType::Grayscale);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&[255u8; 64 * 64])?;
    }
    let cut = data.path().join("cut.png");
    std::fs::write(&cut, &png[..png.len() / 2])?;
    id(c, "sketch-file").await?.send_keys(&cut.display().to_string()).await?;
    until(c, "document.getElementById('sketch-error').textContent.includes('cut short')", 10)
        .await?;
    let status = text(c, "inputs-status").await?;
    assert!(!status.contains("cut.png"), "the cut picture is not loaded: {status}");

    // A long training, named when it is posted.
    id(c, "use-example").await?.click().await?;
    until(c, "!document.getElementById('step-train').disabled", 30).await?;
    js(
        c,
        "const s = document.getElementById('train-config'); s.value = 'custom'; \
         s.dispatchEvent(new Event('change')); document.getElementById('train-config-json').value = \
         JSON.stringify({ initial: { iterations: 50000 }, augmentation: { enabled: false } });",
    )
    .await?;
    id(c, "model-name").await?.send_keys("reload me").await?;
    id(c, "train").await?.click().await?;
    let running = "document.querySelector('#job-list li[data-status=running]')";
    until(c, running, 60).await?;
    let job_id = js(c, &format!("return {running}.dataset.jobId;")).await?;
    let job_id = job_id.as_str().ok_or("no job id")?.to_string();
    let api_job = get_json(&server, &format!("/v1/training-jobs/{job_id}"));
    assert_eq!(api_job["name"], "reload me", "the name went with the job: {api_job}");

    // Reload: the page lists the job by its name and follows it again.
    c.refresh().await?;
    until(c, "document.body.dataset.ready === 'true'", 20).await?;
    until(c, &format!("{running} && {running}.textContent.includes('reload me')"), 20).await?;
    until(c, "document.getElementById('training-title').textContent.includes('reload me')", 20)
        .await?;
    let before =
        js(c, "return Number(document.getElementById('training-progress').value);").await?;
    let before = before.as_f64().unwrap_or(0.0);
    until(c, &format!("Number(document.getElementById('training-progress').value) > {before}"), 60)
        .await?;
    js(c, "document.getElementById('training').scrollIntoView({ block: 'end' });").await?;
    screenshot(c, "11-reloaded-job.png").await?;

    // Cancel from the page: the job ends cancelled, and the list says so.
    id(c, "cancel-training").await?.click().await?;
    until(c, "document.querySelector('#job-list li[data-status=cancelled]')", 30).await?;
    let ended = get_json(&server, &format!("/v1/training-jobs/{job_id}"));
    assert_eq!(ended["status"], "cancelled", "{ended}");
    let stage = text(c, "training-stage").await?;
    assert!(stage.contains("cancelled"), "the panel says how it ended: {stage}");
    browser.stop().await;
    server.assert_healthy("a reload during training");
    Ok(())
}

/// A page of another origin: a loopback HTTP server answering every request with one HTML
/// page, until dropped. Its origin is known before the page ([`OtherOrigin::serve`]).
struct OtherOrigin {
    origin: String,
    listener: Option<TcpListener>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl OtherOrigin {
    fn bind() -> TestResult<OtherOrigin> {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let origin = format!("http://{}", listener.local_addr()?);
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        Ok(OtherOrigin { origin, listener: Some(listener), stop, thread: None })
    }

    /// Answers every request with `html` from now on.
    fn serve(&mut self, html: String) {
        use std::io::{BufRead as _, Write as _};
        let listener = self.listener.take().expect("served once");
        let stopped = self.stop.clone();
        self.thread = Some(std::thread::spawn(move || {
            for stream in listener.incoming() {
                if stopped.load(std::sync::atomic::Ordering::SeqCst) {
                    return;
                }
                let Ok(mut stream) = stream else { continue };
                let Ok(read) = stream.try_clone() else { continue };
                let mut lines = std::io::BufReader::new(read).lines();
                // The request's head, to its empty line; the page is the answer to anything.
                while lines.next().is_some_and(|l| l.is_ok_and(|l| !l.is_empty())) {}
                let head = format!(
                    "HTTP/1.1 200 OK\r\ncontent-type: text/html; charset=utf-8\r\n\
                     content-length: {}\r\ncache-control: no-store\r\nconnection: close\r\n\r\n",
                    html.len()
                );
                let _ = stream
                    .write_all(head.as_bytes())
                    .and_then(|()| stream.write_all(html.as_bytes()));
            }
        }));
    }
}

impl Drop for OtherOrigin {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            // Wakes the accept loop, which then sees the flag.
            let _ = std::net::TcpStream::connect(self.origin.trim_start_matches("http://"));
            let _ = thread.join();
        }
    }
}

/// Another frontend: it imports the client from the server named in its query (`?server=`)
/// and keeps it as `window.hp`; `window.caught(promise)` is what a rejection carries.
const OTHER_FRONTEND: &str = r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Another frontend</title>
<script type="module">
window.caught = async (promise) => {
  try {
    await promise;
    return null;
  } catch (e) {
    const { name, message, status, title, detail, type, retryAfter } = e;
    return { name, message, status, title, detail, type, retryAfter, isApiError: e instanceof window.hp.ApiError };
  }
};
const server = new URLSearchParams(location.search).get("server");
import(`${server}/client/v1/api.js`).then(
  (module) => { window.hp = module; window.outcome = "imported"; },
  (e) => { window.outcome = `refused: ${e}`; },
);
</script></head><body><p>A page of another origin.</p></body></html>
"#;

/// Runs `body` (an async function's body; `arguments` are `args`) in the page; its result.
async fn in_page(client: &Client, body: &str, args: Vec<Value>) -> TestResult<Value> {
    let script = format!(
        "const args = [...arguments]; const done = args.pop(); \
         (async function () {{ {body} }}).apply(null, args).then(done, (e) => done({{ thrown: String(e) }}));"
    );
    let value = client.execute_async(&script, args).await?;
    assert!(value.get("thrown").is_none(), "the page's script threw: {value}");
    Ok(value)
}

/// The JavaScript client as another frontend uses it, in a real browser: a page of another
/// origin that `--cors-origins` allows imports it from its stable URL (one that is not allowed
/// cannot) and gets every failure as an ApiError with the problem's fields: 401 without the
/// token or with a wrong one, 404, 400, no answer at all (status 0); a full queue's 429 whose
/// `Retry-After` (30 s) is over the wait cap comes back at once, a full event-stream 429 is
/// waited out (its 5 s) and retried into a stream; retries of 503 are bounded, honour an HTTP
/// date, stop with an abort, and reuse a creating call's Idempotency-Key, which the server
/// honours. The server trains nothing (`--role api`), so a queued job stays queued.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_origins_page_uses_the_javascript_client() -> TestResult {
    const TOKEN: &str = "s3cret-token";
    let mut allowed = OtherOrigin::bind()?;
    allowed.serve(OTHER_FRONTEND.to_string());
    let mut refused = OtherOrigin::bind()?;
    refused.serve(OTHER_FRONTEND.to_string());
    let data = temp_dir("studio-client");
    let server = Server::start(
        data.path(),
        &[
            "--api-token",
            TOKEN,
            "--cors-origins",
            &allowed.origin,
            "--role",
            "api",
            "--max-queued-jobs",
            "1",
            "--max-event-stream-secs",
            "4",
        ],
    );
    let browser = Browser::start(1024, 768).await?;
    let c = browser.client();

    c.goto(&format!("{}/?server={}", refused.origin, server.base)).await?;
    until(c, "window.outcome !== undefined", 20).await?;
    let outcome = js(c, "return window.outcome;").await?;
    assert!(outcome.as_str().is_some_and(|o| o.starts_with("refused")), "not allowed: {outcome}");
    c.goto(&format!("{}/?server={}", allowed.origin, server.base)).await?;
    until(c, "window.outcome !== undefined", 20).await?;
    assert_eq!(js(c, "return window.outcome;").await?, json!("imported"));

    // Errors: the problem's status, title, detail and type.
    let errors = in_page(
        c,
        "const [token] = arguments; const { Client } = window.hp; \
         const api = new Client({ token }); \
         return { base: new Client().baseUrl, \
           anonymous: await caught(new Client().models()), \
           wrong: await caught(new Client({ token: 'not-it' }).models()), \
           missing: await caught(api.model('00000000-0000-4000-8000-000000000000')), \
           bad: await caught(api.models({ limit: 1000 })), \
           offline: await caught(new Client({ baseUrl: 'http://127.0.0.1:1', token }).models()), \
           listed: await api.models() };",
        vec![json!(TOKEN)],
    )
    .await?;
    assert_eq!(errors["base"], json!(server.base), "by default, the server the module came from");
    let anonymous = &errors["anonymous"];
    assert_eq!(anonymous["isApiError"], json!(true), "{errors}");
    assert_eq!(anonymous["name"], "ApiError");
    assert_eq!(anonymous["status"], 401);
    assert_eq!(anonymous["title"], "Unauthorized");
    assert_eq!(anonymous["type"], "about:blank");
    let text = |v: &Value| v.as_str().unwrap_or_default().to_string();
    assert!(text(&anonymous["detail"]).contains("Authorization: Bearer"), "{anonymous}");
    assert_eq!(anonymous["message"], anonymous["detail"]);
    assert_eq!(errors["wrong"]["status"], 401);
    assert!(text(&errors["wrong"]["detail"]).contains("not this server's"), "{errors}");
    let missing = &errors["missing"];
    assert_eq!((&missing["status"], &missing["title"]), (&json!(404), &json!("Not Found")));
    assert_eq!(missing["detail"], "model `00000000-0000-4000-8000-000000000000` does not exist");
    let bad = &errors["bad"];
    assert_eq!((&bad["status"], &bad["title"]), (&json!(400), &json!("Bad Request")));
    assert_eq!(bad["detail"], "limit 1000: must be in 1..=100");
    let offline = &errors["offline"];
    assert_eq!(
        (&offline["isApiError"], &offline["status"]),
        (&json!(true), &json!(0)),
        "{offline}"
    );
    assert_eq!(offline["title"], "Network error");
    assert!(text(&offline["detail"]).starts_with("cannot reach the service"), "{offline}");
    assert_eq!(errors["listed"]["items"], json!([]), "with the token, the models");

    // A real job queued from the page, then a full queue: its Retry-After is past the cap,
    // so the call ends at once with it, after one try.
    let queued = in_page(
        c,
        "const [token, server] = arguments; const { Client } = window.hp; \
         const api = new Client({ token }); \
         const obj = await (await fetch(`${server}/studio/example/scene.obj`)).blob(); \
         const sketch = await (await fetch(`${server}/studio/example/sketch.svg`)).blob(); \
         const mesh = await api.uploadMesh(new File([obj], 'scene.obj')); \
         const job = await api.createTrainingJob({ mesh_id: mesh.id, sketch, name: 'queued' }); \
         const keys = []; \
         const counted = new Client({ token, fetch: (url, init) => { \
           keys.push(init.headers['Idempotency-Key']); return fetch(url, init); } }); \
         const started = performance.now(); \
         const full = await caught(counted.createTrainingJob({ mesh_id: mesh.id, sketch })); \
         return { mesh, job, full, keys, ms: performance.now() - started };",
        vec![json!(TOKEN), json!(server.base)],
    )
    .await?;
    assert_eq!(queued["mesh"]["file_name"], "scene.obj", "{queued}");
    assert_eq!(
        (&queued["job"]["status"], &queued["job"]["name"]),
        (&json!("queued"), &json!("queued"))
    );
    let full = &queued["full"];
    assert_eq!(
        (&full["status"], &full["title"]),
        (&json!(429), &json!("Too Many Requests")),
        "{queued}"
    );
    assert_eq!(full["retryAfter"], 30, "Retry-After read across origins: {full}");
    assert!(text(&full["detail"]).contains("--max-queued-jobs 1"), "{full}");
    let keys = queued["keys"].as_array().ok_or("keys")?;
    assert_eq!(keys.len(), 1, "not retried: {queued}");
    let key = text(&keys[0]);
    assert!(key.len() == 32 && key.chars().all(|c| c.is_ascii_hexdigit()), "{key}");
    assert!(queued["ms"].as_f64().unwrap_or(f64::MAX) < 5000.0, "not waited: {queued}");

    // Every event stream the job may have, held by this test: the page's is refused (429,
    // Retry-After 5 s), waits, and its retry opens once the held ones have reached their
    // 4 s bound.
    let job_id = text(&queued["job"]["id"]);
    let events = server.url(&format!("/v1/training-jobs/{job_id}/events"));
    let held: Vec<_> = (0..8)
        .map(|_| client().get(&events).bearer_auth(TOKEN).send())
        .collect::<Result<_, _>>()?;
    assert!(held.iter().all(|r| r.status() == 200), "8 streams open");
    let followed = in_page(
        c,
        "const [token, job] = arguments; const { Client } = window.hp; \
         const tries = []; const seen = []; const stop = new AbortController(); \
         const api = new Client({ token, fetch: (url, init) => { tries.push(url); return fetch(url, init); } }); \
         const started = performance.now(); \
         const end = await caught(api.events(job, (name, data) => { \
           seen.push([name, data.status]); if (name === 'progress') stop.abort(); }, { signal: stop.signal })); \
         return { end, seen, tries: tries.length, ms: performance.now() - started };",
        vec![json!(TOKEN), json!(job_id)],
    )
    .await?;
    assert_eq!(followed["tries"], 2, "refused once, then the stream: {followed}");
    let ms = followed["ms"].as_f64().unwrap_or(0.0);
    assert!((4900.0..15000.0).contains(&ms), "waited its Retry-After (5 s): {followed}");
    assert_eq!(followed["seen"], json!([["progress", "queued"]]), "{followed}");
    assert_eq!(
        (&followed["end"]["name"], &followed["end"]["isApiError"]),
        (&json!("AbortError"), &json!(false))
    );

    // The event reader, fed by an injected fetch: a CRLF split between two chunks and lines
    // ending in CR alone still make two events; a stream that closes before the end or its
    // time bound rejects (status 0) rather than resolving like a time bound.
    let read = in_page(
        c,
        "const { Client } = window.hp; \
         const body = (chunks) => new ReadableStream({ start(s) { const e = new TextEncoder(); \
           for (const x of chunks) s.enqueue(e.encode(x)); s.close(); } }); \
         const api = (chunks) => new Client({ fetch: async () => new Response(body(chunks), \
           { headers: { 'Content-Type': 'text/event-stream' } }) }); \
         const seen = []; \
         const end = await api(['event: progress\\r\\ndata: {\"progress\":0.5}\\r', \
           '\\n\\r\\nevent: end\\rdata: {\"status\":\"succeeded\"}\\r\\r']) \
           .events('j', (name, data) => seen.push([name, data])); \
         const closed = await caught(api(['event: progress\\ndata: {}\\n\\n']).events('j')); \
         return { seen, end, closed };",
        vec![],
    )
    .await?;
    assert_eq!(
        read["seen"],
        json!([["progress", {"progress": 0.5}], ["end", {"status": "succeeded"}]]),
        "{read}"
    );
    assert_eq!(read["end"]["status"], "succeeded", "{read}");
    assert_eq!(
        (&read["closed"]["isApiError"], &read["closed"]["status"]),
        (&json!(true), &json!(0))
    );

    // Retries with an injected fetch: bounded, told by an HTTP date, stopped by an abort; a
    // creating call sends its key again, and the server holds it to that request.
    let retried = in_page(
        c,
        "const [token] = arguments; const { Client } = window.hp; \
         const refusal = (status, title, after) => new Response( \
           JSON.stringify({ type: 'about:blank', title, status, detail: `${title}, injected` }), \
           { status, headers: { 'Content-Type': 'application/problem+json', 'Retry-After': after } }); \
         let n = 0; \
         const busy = await caught(new Client({ token, fetch: async () => { n++; \
           return refusal(503, 'Service Unavailable', '0'); } }).models()); \
         const busyTries = n; n = 0; \
         const once = await caught(new Client({ token, retries: 0, fetch: async () => { n++; \
           return refusal(429, 'Too Many Requests', '0'); } }).models()); \
         const onceTries = n; n = 0; \
         const dated = new Client({ token, fetch: async (url, init) => ++n === 1 \
           ? refusal(503, 'Service Unavailable', new Date(Date.now() + 2000).toUTCString()) : fetch(url, init) }); \
         let started = performance.now(); \
         const page = await dated.models(); \
         const datedMs = performance.now() - started; const datedTries = n; \
         const stop = new AbortController(); setTimeout(() => stop.abort(), 300); started = performance.now(); \
         const aborted = await caught(new Client({ token, fetch: async () => \
           refusal(503, 'Service Unavailable', '5') }).models({}, { signal: stop.signal })); \
         const abortedMs = performance.now() - started; \
         const keys = []; \
         const flaky = new Client({ token, fetch: async (url, init) => { \
           keys.push(init.headers['Idempotency-Key']); \
           return keys.length === 1 ? refusal(503, 'Service Unavailable', '1') : fetch(url, init); } }); \
         const triangle = new File(['v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nf 1 2 3\\n'], 'triangle.obj'); \
         started = performance.now(); \
         const mesh = await flaky.uploadMesh(triangle, { up: '+z' }); \
         const meshMs = performance.now() - started; \
         const other = new File(['v 0 0 0\\nv 2 0 0\\nv 0 2 0\\nf 1 2 3\\n'], 'other.obj'); \
         const reused = await caught(new Client({ token }).uploadMesh(other, { idempotencyKey: keys[0] })); \
         return { busy, busyTries, once, onceTries, page, datedMs, datedTries, aborted, abortedMs, \
           keys, mesh, meshMs, reused };",
        vec![json!(TOKEN)],
    )
    .await?;
    let r = &retried;
    assert_eq!(
        (&r["busy"]["status"], &r["busyTries"]),
        (&json!(503), &json!(3)),
        "3 tries at most: {r}"
    );
    assert_eq!(r["busy"]["detail"], "Service Unavailable, injected");
    assert_eq!(
        (&r["once"]["status"], &r["onceTries"]),
        (&json!(429), &json!(1)),
        "retries: 0: {r}"
    );
    assert_eq!(r["once"]["retryAfter"], 0);
    assert_eq!((&r["page"]["items"], &r["datedTries"]), (&json!([]), &json!(2)), "{r}");
    let dated_ms = r["datedMs"].as_f64().unwrap_or(0.0);
    assert!((900.0..5000.0).contains(&dated_ms), "waited until the HTTP date: {r}");
    assert_eq!(
        (&r["aborted"]["name"], &r["aborted"]["isApiError"]),
        (&json!("AbortError"), &json!(false))
    );
    assert!(r["abortedMs"].as_f64().unwrap_or(f64::MAX) < 2000.0, "the abort ends the wait: {r}");
    let keys = r["keys"].as_array().ok_or("keys")?;
    assert!(keys.len() == 2 && keys[0] == keys[1], "one key for both tries: {r}");
    assert_eq!(
        (&r["mesh"]["file_name"], &r["mesh"]["up_axis"]),
        (&json!("triangle.obj"), &json!("+z"))
    );
    assert!(r["meshMs"].as_f64().unwrap_or(0.0) >= 950.0, "after its Retry-After: {r}");
    let reused = &r["reused"];
    assert_eq!(reused["status"], 422, "the server knows the key from the retry: {r}");
    assert!(text(&reused["detail"]).contains("Idempotency-Key"), "{reused}");

    // Every other method against the real server, on an imported model (a small valid
    // `.hpm`, the fuzzer's seed: a cube, width-4 layers), the meshes and the queued job.
    let hpm =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/seeds/hpm/cube_width4.hpm"))?;
    let methods = in_page(
        c,
        "const [token, bytes, job, meshId] = arguments; const { Client } = window.hp; \
         const api = new Client({ token }); \
         const file = new File([new Uint8Array(bytes)], 'cube.hpm'); \
         const model = await api.importModel(file); \
         const named = await api.renameModel(model.id, 'cube'); \
         const unnamed = await api.renameModel(model.id, null); \
         const svg = await api.render(model.id, { azimuth_deg: 30, layers: ['deviated', 'analytic'] }); \
         const drawing = await api.render(model.id, { format: 'json' }); \
         const png = await api.render(model.id, { format: 'png', scale: 0.5 }); \
         const camera = { ...model.training_camera, image: { width: 64, height: 48 } }; \
         const inCamera = await api.render(model.id, { camera, format: 'json' }); \
         const turn = await api.turntable(model.id, { azimuth_step_deg: 60 }); \
         const apng = await api.turntable(model.id, { azimuth_step_deg: 60, format: 'png' }); \
         const downloaded = new Uint8Array(await (await api.downloadModel(model.id)).arrayBuffer()); \
         const full = await api.model(model.id); const listed = await api.models({ order: 'desc' }); \
         await api.deleteModel(model.id); const deleted = await caught(api.model(model.id)); \
         const meshes = await api.meshes({ limit: 10 }); const mesh = await api.mesh(meshId); \
         const jobs = await api.trainingJobs({ status: 'queued' }); \
         const waited = await api.trainingJob(job, { wait: 1 }); \
         const attempts = await api.trainingJobAttempts(job); \
         const cancelled = await api.cancelTrainingJob(job); await api.deleteTrainingJob(job); \
         const gone = await caught(api.trainingJob(job)); \
         const noSketch = await caught(api.fitCamera({ mesh_id: meshId })); \
         const triangle = (await api.meshes()).items.find((m) => m.file_name === 'triangle.obj'); \
         await api.deleteMesh(triangle.id); const meshGone = await caught(api.mesh(triangle.id)); \
         return { model: model.id, named: named.name, unnamed: unnamed.name, svg: svg.slice(0, 200), \
           curves: drawing.curves.length, png: [png.type, png.size], inCamera: inCamera.image, \
           turn: turn.views.map((v) => v.azimuth_deg), apng: apng.type, \
           same: downloaded.length === bytes.length && downloaded.every((b, i) => b === bytes[i]), \
           config: typeof full.config, listed: listed.items.map((m) => m.id), deleted: deleted.status, \
           meshes: meshes.items.length, mesh: mesh.file_name, jobs: jobs.items.map((j) => j.id), \
           waited: waited.status, attempts: attempts.items, cancelled: cancelled.status, gone: gone.status, \
           noSketch, meshGone: meshGone.status };",
        vec![json!(TOKEN), json!(hpm), json!(job_id), queued["mesh"]["id"].clone()],
    )
    .await?;
    let m = &methods;
    assert_eq!((&m["named"], &m["unnamed"]), (&json!("cube"), &Value::Null), "{m}");
    assert!(text(&m["svg"]).contains("<svg"), "SVG text: {m}");
    assert!(m["curves"].as_u64().unwrap_or(0) > 0, "a Drawing: {m}");
    assert_eq!(m["png"][0], "image/png");
    assert!(m["png"][1].as_u64().unwrap_or(0) > 100, "a PNG Blob: {m}");
    assert_eq!(m["inCamera"], json!({"width": 64, "height": 48}), "in the camera given: {m}");
    assert_eq!(m["turn"], json!([-60, 0, 60]), "{m}");
    assert_eq!(m["apng"], "image/png");
    assert_eq!(m["same"], json!(true), "the downloaded file is the imported one: {m}");
    assert_eq!(m["config"], "object");
    assert_eq!(m["listed"], json!([m["model"]]));
    assert_eq!(m["deleted"], 404);
    assert_eq!((&m["meshes"], &m["mesh"]), (&json!(2), &json!("scene.obj")), "{m}");
    assert_eq!(m["jobs"], json!([job_id]));
    assert_eq!((&m["waited"], &m["attempts"]), (&json!("queued"), &json!([])), "{m}");
    assert_eq!((&m["cancelled"], &m["gone"]), (&json!("cancelled"), &json!(404)), "{m}");
    assert_eq!(
        (&m["noSketch"]["status"], &m["noSketch"]["title"]),
        (&json!(400), &json!("Bad Request"))
    );
    assert_eq!(m["noSketch"]["detail"], "missing form field `sketch`", "{m}");
    assert_eq!(m["meshGone"], 404);

    drop(held);
    browser.stop().await;
    server.assert_healthy("another origin's page");
    Ok(())
}

/// The JavaScript client chapter's example page, as written (docs/javascript-client.md),
/// served from another origin: without the token it shows the server's 401, without files
/// the 400 naming the field, and with the example's mesh, sketch and camera it trains,
/// following the progress, and shows the model's eight views as pictures.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_javascript_chapters_example_page_runs_as_written() -> TestResult {
    const TOKEN: &str = "s3cret-token";
    let chapter =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/javascript-client.md"))?;
    let page = chapter.split("```html\n").nth(1).and_then(|rest| rest.split("\n```").next());
    let page = page.ok_or("the chapter has an html block")?;
    assert!(page.contains(r#"from "http://127.0.0.1:8080/client/v1/api.js""#), "{page}");
    let mut other = OtherOrigin::bind()?;
    let data = temp_dir("studio-client-example");
    let server =
        Server::start(data.path(), &["--api-token", TOKEN, "--cors-origins", &other.origin]);
    other.serve(page.replace("http://127.0.0.1:8080", &server.base));
    let browser = Browser::start(1024, 768).await?;
    let c = browser.client();
    c.goto(&format!("{}/", other.origin)).await?;
    let status = "document.getElementById('status').textContent";

    id(c, "train").await?.click().await?;
    until(c, &format!("{status}.startsWith('401 Unauthorized: ')"), 20).await?;
    id(c, "token").await?.send_keys(TOKEN).await?;
    id(c, "train").await?.click().await?;
    until(c, &format!("{status} === '400 Bad Request: missing form field `sketch`'"), 20).await?;

    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    for (input, file) in
        [("mesh", "scene.obj"), ("sketch", "sketch.svg"), ("camera", "camera.json")]
    {
        id(c, input).await?.send_keys(&examples.join(file).display().to_string()).await?;
    }
    id(c, "train").await?.click().await?;
    until(c, "Number(document.getElementById('progress').value) > 0", 60).await?;
    until(c, "document.querySelectorAll('#views img').length === 8", 180).await?;
    until(c, "[...document.querySelectorAll('#views img')].every((i) => i.complete)", 20).await?;
    let views = js(
        c,
        "return [...document.querySelectorAll('#views img')].map((i) => [i.alt, i.naturalWidth]);",
    )
    .await?;
    let views = views.as_array().ok_or("views")?;
    for (k, view) in views.iter().enumerate() {
        assert_eq!(view[0], json!(format!("azimuth {}°", 45 * k)), "{views:?}");
        assert_eq!(view[1], 512, "a PNG at half the camera's 1024 px: {views:?}");
    }
    let shown = js(c, &format!("return {status};")).await?;
    let models = get_json_with_token(&server, "/v1/models", TOKEN);
    let model = models["items"][0]["id"].as_str().ok_or("a model")?;
    assert_eq!(shown, json!(format!("model {model}")));
    assert_eq!(models["items"][0]["name"], "eight views");
    browser.stop().await;
    server.assert_healthy("the chapter's page");
    Ok(())
}

/// `GET path` with the bearer token, as JSON.
fn get_json_with_token(server: &Server, path: &str, token: &str) -> Value {
    json(client().get(server.url(path)).bearer_auth(token).send().expect("an answer"))
}

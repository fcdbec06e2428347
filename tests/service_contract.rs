//! The contract: `openapi.yaml` (served at /openapi.yaml) against the running server,
//! checked by schemathesis (PyPI; `scripts/schemathesis.sh` installs it into a cached venv).
//! The test fails — it does not skip — when schemathesis cannot be installed or run.

mod service_common;

use std::process::Command;

use service_common::*;

const CHECKS: &str = "not_a_server_error,status_code_conformance,content_type_conformance,response_headers_conformance,response_schema_conformance,use_after_free,ensure_resource_availability";

#[test]
fn openapi_describes_every_route() {
    let root = env!("CARGO_MANIFEST_DIR");
    let routes = std::fs::read_to_string(format!("{root}/src/service/routes.rs")).unwrap();
    let spec = std::fs::read_to_string(format!("{root}/openapi.yaml")).unwrap();
    let mut seen = 0;
    for line in routes.lines().map(str::trim).filter(|l| l.starts_with(".route(\"")) {
        let path = line.trim_start_matches(".route(\"").split('"').next().unwrap();
        let top_level = ["/healthz", "/readyz", "/metrics", "/openapi.yaml"].contains(&path);
        let full = if top_level { path.to_string() } else { format!("/v1{path}") };
        assert!(spec.contains(&format!("\n  {full}:\n")), "openapi.yaml does not describe {full}");
        seen += 1;
    }
    assert_eq!(seen, 12, "the route list was read");
}

#[test]
fn server_conforms_to_openapi() {
    let root = env!("CARGO_MANIFEST_DIR");
    let installed = Command::new("bash")
        .arg(format!("{root}/scripts/schemathesis.sh"))
        .output()
        .expect("bash runs");
    assert!(
        installed.status.success(),
        "schemathesis could not be installed:\n{}",
        String::from_utf8_lossy(&installed.stderr)
    );
    let schemathesis = String::from_utf8_lossy(&installed.stdout)
        .lines()
        .last()
        .unwrap_or_default()
        .trim()
        .to_string();
    let dir = temp_dir("contract");
    let server = Server::start(dir.path(), &[]);
    // A real model, so the read-only model routes (renders above all) answer 200 with
    // generated parameters instead of 404: schemathesis.toml pins their `id` to it.
    let job = json(post_job(&server, &spot_inputs(), None, QUICK_CONFIG));
    let job = wait_job(
        &server,
        job["id"].as_str().unwrap(),
        std::time::Duration::from_secs(180),
        finished,
    );
    assert_eq!(job["status"], "succeeded", "{job}");
    let model_id = job["model_id"].as_str().unwrap();
    let pinned: String = ["getModel", "downloadModel", "renderModel", "renderModelWithCamera"]
        .iter()
        .map(|op| format!("[[operations]]\ninclude-operation-id = \"{op}\"\nparameters = {{ \"path.id\" = \"{model_id}\" }}\n\n"))
        .collect();
    std::fs::write(dir.path().join("schemathesis.toml"), pinned).unwrap();
    let seed = std::env::var("HP_SCHEMATHESIS_SEED").unwrap_or_else(|_| "1".into());
    let out = Command::new(&schemathesis)
        .args(["run", &server.url("/openapi.yaml"), "--url", &server.base, "--checks", CHECKS])
        .args([
            "--phases",
            "examples,coverage,fuzzing,stateful",
            "--max-examples",
            "30",
            "--workers",
            "2",
            "--seed",
            &seed,
        ])
        .current_dir(dir.path())
        .env("NO_COLOR", "1")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {schemathesis}: {e}"));
    let report = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "schemathesis found failures:\n{report}\nserver log:\n{}",
        server.log()
    );
    assert!(report.contains("passed") && !report.contains(" failed"), "{report}");
    let metrics = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(
        metrics.contains(r#"route="/v1/models/{id}/render",status="200""#),
        "generated renders succeeded: {metrics}"
    );
    assert_eq!(get_json(&server, "/healthz")["status"], "ok");
}

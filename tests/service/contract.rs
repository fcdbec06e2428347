//! The contract: `openapi.yaml` is the document the routes generate (and /openapi.yaml
//! serves), a real validator accepts it, and the running server conforms to it, checked by
//! schemathesis. Both tools come from PyPI (`scripts/pypi-tool.sh` installs them into cached
//! venvs); the tests fail — they do not
//! skip — when a tool cannot be installed or run.

use std::process::Command;

use crate::common::*;

/// Runs a `scripts/` installer; the tool's path (its last line of output).
const CHECKS: &str = concat!(
    "not_a_server_error,status_code_conformance,content_type_conformance,",
    "response_headers_conformance,response_schema_conformance,use_after_free,",
    "ensure_resource_availability"
);

/// The committed `openapi.yaml` is the document the code generates (and `/openapi.yaml`
/// serves); with `HP_UPDATE_OPENAPI=1` this test rewrites it.
#[test]
fn committed_openapi_is_generated() {
    let path = format!("{}/openapi.yaml", env!("CARGO_MANIFEST_DIR"));
    let generated = human_perspective::service::routes::openapi_yaml().unwrap();
    if std::env::var_os("HP_UPDATE_OPENAPI").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "openapi.yaml is not the document the routes generate; update it with\n    \
         source scripts/env.sh && HP_UPDATE_OPENAPI=1 cargo test --release --test \
         service_contract committed_openapi_is_generated"
    );
    for path in [
        "/healthz",
        "/v1/meshes/{id}",
        "/v1/training-jobs/{id}",
        "/v1/training-jobs/{id}/events",
        "/v1/models/{id}/render",
        "/v1/models/{id}/turntable",
        "/v1/contours",
        "/client/v1/api.js",
    ] {
        assert!(committed.contains(&format!("\n  {path}:\n")), "{path} is described");
    }
}

/// A real validator (openapi-spec-validator, PyPI) accepts the committed document; the
/// test fails, not skips, when the validator cannot be installed.
#[test]
fn openapi_passes_a_validator() {
    let root = env!("CARGO_MANIFEST_DIR");
    let validator = pypi_tool("openapi-spec-validator");
    let checked = Command::new(&validator)
        .arg(format!("{root}/openapi.yaml"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run {validator}: {e}"));
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&checked.stdout),
        String::from_utf8_lossy(&checked.stderr)
    );
    assert!(
        checked.status.success() && report.contains(": OK"),
        "openapi.yaml is invalid:\n{report}"
    );
    // The validator is not a rubber stamp: a dangling reference fails it.
    let broken_path =
        std::env::temp_dir().join(format!("hp-broken-openapi-{}.yaml", std::process::id()));
    let committed = std::fs::read_to_string(format!("{root}/openapi.yaml")).unwrap();
    std::fs::write(
        &broken_path,
        committed.replace("#/components/responses/NotFound", "#/components/responses/Gone"),
    )
    .unwrap();
    let broken = Command::new(&validator).arg(&broken_path).output().unwrap();
    let _ = std::fs::remove_file(&broken_path);
    assert!(!broken.status.success(), "the validator rejects a dangling $ref");
}

#[test]
fn server_conforms_to_openapi() {
    let schemathesis = pypi_tool("schemathesis");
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
    let pinned: String = [
        "getModel",
        "updateModel",
        "downloadModel",
        "renderModel",
        "renderModelWithCamera",
        "renderTurntable",
    ]
    .iter()
    .map(|op| {
        format!(
            "[[operations]]\ninclude-operation-id = \"{op}\"\n\
                 parameters = {{ \"path.id\" = \"{model_id}\" }}\n\n"
        )
    })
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

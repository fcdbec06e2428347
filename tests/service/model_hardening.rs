//! Issue 11, through the running server: model files that would have imported and then
//! failed every render (an embedded mesh that is not OBJ, a training camera of width 0), or
//! allocated gigabytes before their weights were checked (metadata claiming 4096 × 16), are
//! 422s naming what is wrong and store nothing; a training configuration whose estimated
//! cost is over the budget (`--max-training-seconds`) is a 422 with the estimate, naming
//! the fields that drive it. After each, `/healthz` answers and the peak RSS stays bounded.

use crate::hostile;

use crate::common::*;
use hostile::model_file_bytes;
use human_perspective::io::camera::ImageSize;
use human_perspective::learning::model_file::ModelMetadata;
use reqwest::blocking::multipart::Form;

/// A small model of spot whose metadata and embedded mesh `change` alters.
fn model_file(change: impl FnOnce(&mut ModelMetadata, &mut Option<Vec<u8>>)) -> Vec<u8> {
    let obj = mesh_bytes("spot");
    let camera = camera_for(&obj, ImageSize { width: 256, height: 256 });
    model_file_bytes(obj, &camera, change)
}

fn import(server: &Server, hpm: Vec<u8>) -> reqwest::blocking::Response {
    let form = Form::new().part("model", part(hpm, "model.hpm"));
    client().post(server.url("/v1/models")).multipart(form).send().unwrap()
}

#[test]
fn a_model_file_that_imports_renders_and_one_that_would_not_is_a_422() {
    let dir = temp_dir("model-hardening");
    let server = Server::start(dir.path(), &["--torch-threads", "1"]);
    let not_obj = model_file(|_, mesh| *mesh = Some(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec()));
    let zero_width = model_file(|meta, _| meta.training_camera["image"]["width"] = 0.into());
    let huge = model_file(|meta, _| {
        meta.mlp.width = 4096;
        meta.mlp.hidden_layers = 16;
    });
    let too_deep = model_file(|meta, _| meta.mlp.hidden_layers = 3);
    for (what, hpm, mentions) in [
        ("an embedded mesh that is not OBJ", not_obj, "embedded mesh"),
        ("a training camera of width 0", zero_width, "training camera"),
        ("metadata claiming 4096 x 16", huge, "mlp.width 4096"),
        ("weights of another architecture", too_deep, "weight"),
    ] {
        let before = server.peak_rss_mib();
        let detail = assert_problem(import(&server, hpm), 422, what);
        assert!(detail.contains(mentions), "{what}: {detail}");
        // The 4096 × 16 network alone is 1.1 GB: nothing of that size may be allocated.
        let grown = server.peak_rss_mib() - before;
        assert!(grown < 256.0, "{what}: the peak RSS grew by {grown:.0} MiB");
        server.assert_healthy(what);
    }
    assert_eq!(get_json(&server, "/v1/models")["items"].as_array().map(Vec::len), Some(0));

    // A sound file still imports, and its renders work from the model the import loaded.
    let imported = import(&server, model_file(|_, _| {}));
    assert_eq!(imported.status(), 201);
    let id = json(imported)["id"].as_str().unwrap().to_string();
    for query in ["", "?azimuth_deg=30&format=json"] {
        let render =
            client().get(server.url(&format!("/v1/models/{id}/render{query}"))).send().unwrap();
        assert_eq!(render.status(), 200, "render{query}");
    }
    server.assert_healthy("renders");
}

#[test]
fn training_over_the_budget_is_refused_with_the_estimate_and_its_drivers() {
    let dir = temp_dir("training-budget");
    let server = Server::start(dir.path(), &["--torch-threads", "1"]);
    let inputs = spot_inputs();
    // The issue's configuration: ≈ 36 h and > 3 GB per iteration, accepted before.
    let issue = r#"{"mlp": {"width": 1024, "hidden_layers": 16},
        "initial": {"iterations": 100000, "smoothness_pairs": 100000, "depth_pairs": 100000},
        "augmentation": {"enabled": false}}"#;
    let detail = assert_problem(post_job(&server, &inputs, None, issue), 422, "the issue's config");
    for field in [
        "mlp.width 1024",
        "mlp.hidden_layers 16",
        "initial.iterations 100000",
        "initial.smoothness_pairs 100000",
        "peak memory",
        "multiply-adds",
    ] {
        assert!(detail.contains(field), "{field}: {detail}");
    }
    server.assert_healthy("the issue's config");
    // Over the memory budget alone, from the training view's contour samples: wide
    // augmentation on the full batch multiplies them (one view per iteration would not).
    let wide = r#"{"mlp": {"width": 1024, "hidden_layers": 16}, "initial": {"iterations": 1},
        "augmentation": {"rounds": [{"range_deg": 100, "step_deg": 1,
                                     "views_per_iteration": null,
                                     "optim": {"iterations": 1}}]}}"#;
    let detail = assert_problem(post_job(&server, &inputs, None, wide), 422, "wide augmentation");
    assert!(detail.contains("peak memory") && detail.contains("contour samples"), "{detail}");
    let listed = get_json(&server, "/v1/training-jobs");
    assert_eq!(listed["items"].as_array().map(Vec::len), Some(0), "nothing queued: {listed}");

    // The default configuration and a long one are within the default budget…
    for config in ["{}", LONG_CONFIG] {
        let accepted = post_job(&server, &inputs, None, config);
        assert_eq!(accepted.status(), 202, "{config}");
        let id = json(accepted)["id"].as_str().unwrap().to_string();
        client().post(server.url(&format!("/v1/training-jobs/{id}/cancel"))).send().unwrap();
    }
    server.assert_healthy("accepted jobs");
    drop(server);

    // …and the budget is the server's to set.
    let dir = temp_dir("training-budget-low");
    let strict = Server::start(dir.path(), &["--max-training-seconds", "0.5"]);
    let detail = assert_problem(post_job(&strict, &inputs, None, LONG_CONFIG), 422, "strict");
    assert!(detail.contains("initial.iterations 3000") && detail.contains("budget"), "{detail}");
    strict.assert_healthy("a strict budget");
}

//! The service against a real server on a loopback port, through a real HTTP/1.1 client: every
//! route, every error, self-retrieval of database members, overload and time limits, a crash
//! and restart, and that the index folder is never written. The
//! collection is in `common`.

mod common;

use common::{fixture, loopback, mesh, open, start, CLASSES};
use nonrigid_serve::client::{self, HttpResponse};
use nonrigid_serve::{Limits, ServeError, ServeOptions, Server};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Every file under `dir` with its bytes, sorted.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn json(r: &HttpResponse) -> Value {
    r.json()
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&r.body)))
}

fn error_of(r: &HttpResponse) -> String {
    json(r)["error"].as_str().unwrap().to_string()
}

#[test]
fn every_route_answers_and_the_index_is_never_written() {
    let fx = fixture();
    let before = snapshot(fx.index.path());
    let server = start(fx.index.path(), Limits::default());
    let a = server.addr();

    let page = client::get(a, "/").unwrap();
    assert_eq!(page.status, 200);
    let html = String::from_utf8(page.body).unwrap();
    assert!(html.contains("<canvas id=\"gl\"") && html.contains("/app.js"));
    let js = client::get(a, "/app.js").unwrap();
    assert!(js
        .header("content-type")
        .unwrap()
        .starts_with("text/javascript"));
    assert!(String::from_utf8(js.body)
        .unwrap()
        .contains("getContext(\"webgl\""));
    assert!(client::get(a, "/style.css")
        .unwrap()
        .header("content-type")
        .unwrap()
        .starts_with("text/css"));

    // The OpenAPI document names every API route the server has.
    let spec = json(&client::get(a, "/api/openapi.json").unwrap());
    assert!(spec["openapi"].as_str().unwrap().starts_with("3."));
    for route in [
        "/api/query",
        "/api/shapes",
        "/api/shapes/{id}",
        "/api/shapes/{id}/thumbnail.png",
        "/api/shapes/{id}/mesh",
        "/api/classes",
        "/api/runs",
        "/api/health",
        "/api/openapi.json",
        "/report",
    ] {
        assert!(
            spec["paths"].get(route).is_some(),
            "{route} missing from the spec"
        );
    }

    let health = json(&client::get(a, "/api/health").unwrap());
    assert_eq!(health["status"], "ok");
    assert_eq!(health["shapes"], 9);
    assert_eq!(health["runs"], serde_json::json!(["D2"]));
    assert_eq!(health["track_report"], "/report");
    assert_eq!(health["queries_in_flight"], 0);

    let runs = json(&client::get(a, "/api/runs").unwrap());
    assert_eq!(runs["default"], "D2");
    assert_eq!(runs["runs"][0]["name"], "D2");
    assert_eq!(runs["runs"][0]["family"], "d2");

    let classes = json(&client::get(a, "/api/classes").unwrap());
    let mut names: Vec<(String, u64)> = classes["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().into(),
                c["count"].as_u64().unwrap(),
            )
        })
        .collect();
    names.sort();
    assert_eq!(
        names,
        vec![
            ("cylinder".into(), 3),
            ("sphere".into(), 3),
            ("torus".into(), 3)
        ]
    );

    // Paging: the ids of a page are the slice of the collection.
    let page = json(&client::get(a, "/api/shapes?offset=2&limit=3").unwrap());
    assert_eq!(page["total"], 9);
    let ids: Vec<u64> = page["shapes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, vec![2, 3, 4]);
    let torus = json(&client::get(a, "/api/shapes?class=torus").unwrap());
    assert_eq!(torus["total"], 3);
    assert!(torus["shapes"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| s["class"] == "torus"));
    let tail = json(&client::get(a, "/api/shapes?offset=8&limit=50").unwrap());
    assert_eq!(tail["shapes"].as_array().unwrap().len(), 1);

    let one = json(&client::get(a, "/api/shapes/4").unwrap());
    let expected = mesh(1, 1);
    assert_eq!(one["name"], "T4");
    assert_eq!(one["class"], "torus");
    assert_eq!(one["file"], "T4.off");
    assert_eq!(one["vertices"], expected.num_vertices());
    assert_eq!(one["faces"], expected.num_faces());
    assert_eq!(one["watertight"], true);

    // The mesh for the 3-D view is the member's mesh (as f32).
    let m = json(&client::get(a, "/api/shapes/4/mesh").unwrap());
    let pos = m["positions"].as_array().unwrap();
    let tri = m["triangles"].as_array().unwrap();
    assert_eq!(pos.len(), 3 * expected.num_vertices());
    assert_eq!(tri.len(), 3 * expected.num_faces());
    assert_eq!(tri[0].as_u64().unwrap(), expected.triangles[0][0] as u64);
    assert!((pos[1].as_f64().unwrap() - expected.positions[0][1]).abs() < 1e-6);

    // Thumbnails: PNG of the default size, the same bytes from the cache and from the renderer.
    let t = client::get(a, "/api/shapes/4/thumbnail.png").unwrap();
    assert_eq!(t.status, 200);
    assert_eq!(t.header("content-type"), Some("image/png"));
    assert_eq!(&t.body[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(t.body[16..20].try_into().unwrap()), 256);
    let direct = nonrigid_render::thumbnail_png(
        &nonrigid_mesh::io::read_mesh(&fx.files[4]).unwrap(),
        &nonrigid_render::ThumbnailOptions::default(),
    )
    .unwrap();
    assert_eq!(t.body, direct);
    assert_eq!(
        client::get(a, "/api/shapes/4/thumbnail.png").unwrap().body,
        direct
    );

    let report = client::get(a, "/report").unwrap();
    assert_eq!(report.status, 200);
    assert!(String::from_utf8(report.body)
        .unwrap()
        .contains("track report"));

    drop(server);
    assert!(
        before == snapshot(fx.index.path()),
        "serve wrote into the index folder"
    );
}

fn query(a: std::net::SocketAddr, params: &str, body: &[u8]) -> HttpResponse {
    client::post(a, &format!("/api/query?{params}"), body).unwrap()
}

#[test]
fn a_member_finds_itself_first_by_body_and_by_multipart() {
    let fx = fixture();
    let server = start(fx.index.path(), Limits::default());
    let a = server.addr();
    for id in [0usize, 4, 8] {
        let bytes = std::fs::read(&fx.files[id]).unwrap();
        let r = query(a, "top=3&format=off", &bytes);
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        let v = json(&r);
        let results = v["runs"][0]["results"].as_array().unwrap();
        assert_eq!(v["runs"][0]["run"], "D2");
        assert_eq!(results.len(), 3);
        assert_eq!(results[0]["id"], id);
        assert_eq!(results[0]["rank"], 1);
        assert_eq!(results[0]["class"], CLASSES[id / 3]);
        assert_eq!(results[0]["dissimilarity"].as_f64().unwrap(), 0.0);
        let d: Vec<f64> = results
            .iter()
            .map(|h| h["dissimilarity"].as_f64().unwrap())
            .collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]), "ranked: {d:?}");
        assert!(v["elapsed_ms"].as_f64().unwrap() > 0.0);
        assert_eq!(v["query"]["vertices"], mesh(id / 3, id % 3).num_vertices());
        use base64::Engine;
        let png = base64::engine::general_purpose::STANDARD
            .decode(v["query"]["thumbnail_png_base64"].as_str().unwrap())
            .unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    // Sniffed format, run=all and no thumbnail; then the same member as a multipart upload
    // (format from the file name) gives the same ranking.
    let bytes = std::fs::read(&fx.files[5]).unwrap();
    let plain = json(&query(a, "run=all&thumbnail=false&top=9", &bytes));
    assert!(plain["query"]["thumbnail_png_base64"].is_null());
    assert_eq!(plain["runs"][0]["results"].as_array().unwrap().len(), 9);
    let boundary = "XbOuNdArYx";
    let mut form = format!(
        "--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"../../T5.off\"\r\nContent-Type: application/octet-stream\r\n\r\n"
    )
    .into_bytes();
    form.extend_from_slice(&bytes);
    form.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
    let ct = format!("multipart/form-data; boundary={boundary}");
    let r = client::request(
        a,
        "POST",
        "/api/query?run=D2&thumbnail=false&top=9",
        &[("Content-Type", &ct)],
        &form,
    )
    .unwrap();
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let multi = json(&r);
    assert_eq!(
        multi["query"]["name"], "T5.off",
        "only the base name is kept"
    );
    assert_eq!(multi["runs"][0]["results"], plain["runs"][0]["results"]);
}

#[test]
fn every_error_has_its_status_and_the_server_carries_on() {
    let fx = fixture();
    let limits = Limits {
        body_bytes: 64 << 10,
        max_vertices: 500,
        ..Limits::default()
    };
    let server = start(fx.index.path(), limits);
    let a = server.addr();
    let sphere = std::fs::read(&fx.files[0]).unwrap(); // 642 vertices
    let torus = std::fs::read(&fx.files[3]).unwrap(); // 450 vertices

    // A malformed mesh: 400 with the parser's message, then a good query still works.
    let r = query(a, "format=off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n");
    assert_eq!(r.status, 400);
    let msg = error_of(&r);
    assert!(
        msg.contains("upload"),
        "the parser's message names the upload: {msg}"
    );
    let r = query(a, "", b"this is no mesh at all");
    assert_eq!(r.status, 400);
    assert!(error_of(&r).contains("cannot tell the mesh format"));
    let r = query(
        a,
        "format=off",
        b"OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 9\n",
    );
    assert_eq!(r.status, 400, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(query(a, "format=off", &torus).status, 200);

    // Limits: body size, vertex count.
    let big = vec![b' '; 100 << 10];
    let r = query(a, "format=off", &big);
    assert_eq!(r.status, 413);
    let r = query(a, "format=off", &sphere);
    assert_eq!(r.status, 413);
    assert!(error_of(&r).contains("642 vertices"));

    // Bad parameters.
    let r = query(a, "run=NoSuchRun", &torus);
    assert_eq!(r.status, 400);
    assert!(error_of(&r).contains("NoSuchRun"));
    assert_eq!(query(a, "run=D2,Nope", &torus).status, 400);
    assert_eq!(query(a, "top=0", &torus).status, 400);
    assert_eq!(query(a, "top=100000", &torus).status, 400);
    assert_eq!(query(a, "format=xyz", &torus).status, 400);
    assert_eq!(query(a, "top=abc", &torus).status, 400);
    assert_eq!(client::get(a, "/api/shapes?limit=0").unwrap().status, 400);

    // Unknown ids and routes.
    for path in [
        "/api/shapes/9",
        "/api/shapes/abc",
        "/api/shapes/-1/mesh",
        "/api/shapes/999/thumbnail.png",
        "/api/shapes/..%2F..%2Fmanifest.json",
        "/api/nothing",
        "/manifest.json",
    ] {
        let r = client::get(a, path).unwrap();
        assert_eq!(r.status, 404, "{path}");
        assert!(!error_of(&r).is_empty());
    }

    // Wrong methods.
    assert_eq!(client::get(a, "/api/query").unwrap().status, 405);
    assert_eq!(client::post(a, "/api/shapes", b"").unwrap().status, 405);
    assert_eq!(
        client::request(a, "DELETE", "/api/shapes/1", &[], b"")
            .unwrap()
            .status,
        405
    );

    // A full queue answers 503 with Retry-After at once; freed, queries go through again.
    let held = server.state().saturate();
    let r = query(a, "format=off", &torus);
    assert_eq!(r.status, 503);
    assert_eq!(r.header("retry-after"), Some("1"));
    drop(held);
    assert_eq!(query(a, "format=off", &torus).status, 200);
    assert_eq!(
        json(&client::get(a, "/api/health").unwrap())["status"],
        "ok"
    );
}

#[test]
fn a_query_past_its_time_limit_gets_504_and_frees_its_slot() {
    let fx = fixture();
    let limits = Limits {
        query_timeout: Duration::from_nanos(1),
        concurrent_describes: 1,
        queued_describes: 0,
        ..Limits::default()
    };
    let server = start(fx.index.path(), limits);
    let a = server.addr();
    let torus = std::fs::read(&fx.files[3]).unwrap();
    let r = query(a, "format=off", &torus);
    assert_eq!(r.status, 504, "{}", String::from_utf8_lossy(&r.body));
    assert!(error_of(&r).contains("time limit"));
    // The abandoned work keeps its slot until it ends, then the slot is free again.
    let t = std::time::Instant::now();
    while server.state().queries_in_flight() > 0 {
        assert!(t.elapsed() < Duration::from_secs(30), "slot never freed");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_killed_server_restarts_with_the_same_answers() {
    let fx = fixture();
    let before = snapshot(fx.index.path());
    let bytes: Vec<Vec<u8>> = [1, 6]
        .iter()
        .map(|&i| std::fs::read(&fx.files[i]).unwrap())
        .collect();
    let answers = |a| -> Vec<Value> {
        bytes
            .iter()
            .map(|b| {
                json(&query(a, "top=9&thumbnail=false&format=off", b))["runs"][0]["results"].clone()
            })
            .collect()
    };
    let first = start(fx.index.path(), Limits::default());
    let expected = answers(first.addr());
    // Kill it while queries are in flight.
    let a = first.addr();
    let flying: Vec<_> = (0..4)
        .map(|i| {
            let b = bytes[i % 2].clone();
            std::thread::spawn(move || client::post(a, "/api/query?format=off", &b))
        })
        .collect();
    std::thread::sleep(Duration::from_millis(5));
    first.kill();
    for f in flying {
        // Answered before the kill or cut off: either way no hang and no panic.
        let _ = f.join().unwrap();
    }
    let second = start(fx.index.path(), Limits::default());
    assert_eq!(answers(second.addr()), expected);
    drop(second);
    assert!(before == snapshot(fx.index.path()));
}

#[test]
fn thumbnails_go_to_the_cache_folder_never_into_the_index() {
    let fx = fixture();
    let cache = tempfile::tempdir().unwrap();
    let before = snapshot(fx.index.path());
    let opts = ServeOptions {
        cache_dir: Some(cache.path().to_path_buf()),
        ..loopback(Limits::default())
    };
    let server = Server::start(open(fx.index.path()), opts.clone()).unwrap();
    let t = client::get(server.addr(), "/api/shapes/2/thumbnail.png").unwrap();
    assert_eq!(t.status, 200);
    drop(server);
    let cached = snapshot(cache.path());
    assert_eq!(cached.len(), 1);
    assert_eq!(cached[0].1, t.body);
    assert!(before == snapshot(fx.index.path()));
    // A restarted server answers from the disk cache with the same bytes.
    let server = Server::start(open(fx.index.path()), opts).unwrap();
    assert_eq!(
        client::get(server.addr(), "/api/shapes/2/thumbnail.png")
            .unwrap()
            .body,
        t.body
    );

    // A cache folder inside the index is refused.
    let inside = ServeOptions {
        cache_dir: Some(fx.index.path().join("thumbnails")),
        ..loopback(Limits::default())
    };
    match Server::start(open(fx.index.path()), inside) {
        Err(ServeError::Invalid(msg)) => assert!(msg.contains("inside the index")),
        other => panic!("expected a refusal, got {:?}", other.map(|s| s.addr())),
    }
}

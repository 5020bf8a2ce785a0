//! A bounded load test on loopback: starts the service over an index in this process, then
//! `--clients` threads send `--queries` queries in all (the index's own meshes in turn, raw
//! bodies) and the latencies are summarised. Any non-200 answer is an error and fails the run.
//!
//! `cargo run --release -p nonrigid-serve --example load -- INDEX [--clients 8] [--queries 200]
//! [--run NAME] [--concurrent N]`

use nonrigid_serve::{client, Limits, ServeOptions, Server};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let Some(dir) = args.first().filter(|a| !a.starts_with("--")) else {
        eprintln!("usage: load INDEX [--clients 8] [--queries 200] [--run NAME] [--concurrent N]");
        std::process::exit(2);
    };
    let clients: usize = flag("--clients").map_or(8, |v| v.parse().expect("--clients"));
    let queries: usize = flag("--queries").map_or(200, |v| v.parse().expect("--queries"));
    let run = flag("--run");
    let index = nonrigid_index::Index::open(&PathBuf::from(dir)).expect("index");
    let bodies: Vec<Vec<u8>> = index
        .manifest
        .shapes
        .iter()
        .filter_map(|s| s.mesh.as_ref())
        .map(|rel| std::fs::read(index.dir().join(rel)).expect("mesh copy"))
        .collect();
    assert!(
        !bodies.is_empty(),
        "the index has no mesh copies to query with"
    );
    let mut limits = Limits {
        queued_describes: clients,
        ..Limits::default()
    };
    if let Some(c) = flag("--concurrent") {
        limits.concurrent_describes = c.parse().expect("--concurrent");
    }
    let concurrent = limits.concurrent_describes;
    let server = Server::start(
        index,
        ServeOptions {
            addr: "127.0.0.1:0".parse().unwrap(),
            limits,
            cache_dir: None,
        },
    )
    .expect("server");
    let addr = server.addr();
    let path = format!(
        "/api/query?top=10&thumbnail=false{}",
        run.map_or(String::new(), |r| format!("&run={r}"))
    );
    let bodies = Arc::new(bodies);
    let next = Arc::new(AtomicUsize::new(0));
    let start = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|_| {
            let (bodies, next, path) = (bodies.clone(), next.clone(), path.clone());
            std::thread::spawn(move || {
                let mut lat = Vec::new();
                let mut errors = Vec::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= queries {
                        return (lat, errors);
                    }
                    let t = Instant::now();
                    match client::post(addr, &path, &bodies[i % bodies.len()]) {
                        Ok(r) if r.status == 200 => lat.push(t.elapsed().as_secs_f64() * 1e3),
                        Ok(r) => errors.push(format!(
                            "{}: {}",
                            r.status,
                            String::from_utf8_lossy(&r.body)
                        )),
                        Err(e) => errors.push(e.to_string()),
                    }
                }
            })
        })
        .collect();
    let mut lat = Vec::new();
    let mut errors = Vec::new();
    for t in threads {
        let (l, e) = t.join().unwrap();
        lat.extend(l);
        errors.extend(e);
    }
    let wall = start.elapsed().as_secs_f64();
    lat.sort_by(f64::total_cmp);
    let pct = |p: f64| lat[((p * (lat.len() - 1) as f64).round() as usize).min(lat.len() - 1)];
    println!(
        "{clients} clients, {queries} queries, {} ok, {} errors, {concurrent} concurrent describes",
        lat.len(),
        errors.len()
    );
    if !lat.is_empty() {
        println!(
            "latency p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; {:.2} queries/s over {:.1} s",
            pct(0.5),
            pct(0.99),
            lat[lat.len() - 1],
            lat.len() as f64 / wall,
            wall
        );
    }
    for e in errors.iter().take(5) {
        eprintln!("error: {e}");
    }
    if !errors.is_empty() {
        std::process::exit(1);
    }
}

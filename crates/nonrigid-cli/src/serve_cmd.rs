//! `nonrigid serve INDEX`: the HTTP API and web page of `nonrigid-serve` over an index.

use crate::error::bad_input;
use nonrigid_serve::{Limits, ServeError, ServeOptions};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Arguments of `nonrigid serve`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// The index folder (never written: thumbnails are cached in memory or under --cache).
    index: PathBuf,
    /// Address to listen on (loopback by default; 0.0.0.0:PORT exposes the service).
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// A folder for rendered thumbnails, outside the index (default: memory only).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Largest request body in MiB.
    #[arg(long, default_value_t = 64)]
    max_body_mib: usize,
    /// Most vertices of an uploaded mesh.
    #[arg(long, default_value_t = 2_000_000)]
    max_vertices: usize,
    /// Most faces of an uploaded mesh.
    #[arg(long, default_value_t = 4_000_000)]
    max_faces: usize,
    /// Time limit of one query in seconds.
    #[arg(long, default_value_t = 120.0)]
    query_timeout: f64,
    /// Queries describing at the same time (default: half the cores, at least 1).
    #[arg(long)]
    concurrent: Option<usize>,
    /// Queries waiting for a describe slot; one more is answered 503.
    #[arg(long, default_value_t = 16)]
    queue: usize,
    /// Largest `top` a query may ask for.
    #[arg(long, default_value_t = 1000)]
    max_top: usize,
}

/// Serves the index until Ctrl-C or SIGTERM.
pub fn run(a: ServeArgs) -> anyhow::Result<()> {
    if !(a.query_timeout.is_finite() && a.query_timeout > 0.0) {
        return Err(bad_input(format!(
            "--query-timeout {}: need a positive number of seconds",
            a.query_timeout
        )));
    }
    let defaults = Limits::default();
    let options = ServeOptions {
        addr: a.addr,
        cache_dir: a.cache,
        limits: Limits {
            body_bytes: a.max_body_mib.saturating_mul(1 << 20),
            max_vertices: a.max_vertices,
            max_faces: a.max_faces,
            query_timeout: Duration::from_secs_f64(a.query_timeout),
            concurrent_describes: a.concurrent.unwrap_or(defaults.concurrent_describes),
            queued_describes: a.queue,
            max_top: a.max_top,
        },
    };
    nonrigid_serve::run(&a.index, options).map_err(|e| match e {
        ServeError::Index(ref i) if i.is_bad_input() => bad_input(e),
        ServeError::Invalid(_) => bad_input(e),
        e => anyhow::Error::new(e),
    })
}

//! `nonrigid serve`: an HTTP API and a web page over a retrieval index ([`nonrigid_index`]).
//!
//! A user drops a mesh on the page at `/`, the server describes it with the index's fitted
//! models and answers the most similar shapes of the collection as thumbnails rendered by the
//! project's rasteriser ([`nonrigid_render`]); the database can be browsed by class and any shape
//! turned in 3-D (a small hand-written WebGL viewer, embedded with the page in the binary, so the
//! page works offline). The routes are listed in [`api`] and described by the OpenAPI 3
//! document served at `/api/openapi.json`.
//!
//! The service is built on axum and tokio. Describing is CPU work, so it runs on tokio's
//! blocking pool behind two semaphores: [`Limits::concurrent_describes`] queries describe at
//! once, and at most [`Limits::queued_describes`] more wait; a query that finds the queue full is
//! answered `503` with `Retry-After` at once instead of piling up. Every query has a time limit
//! (`504` when it runs out; its work holds its slot until it ends, so the bound on CPU work
//! holds). The index folder is never written: thumbnails are cached in memory and, when
//! [`ServeOptions::cache_dir`] is given, on disk there. No request names a file: shapes are
//! addressed by id. Every request is logged through `tracing` with its status and time.
//!
//! ```no_run
//! use nonrigid_serve::{Server, ServeOptions};
//! let index = nonrigid_index::Index::open(std::path::Path::new("idx")).unwrap();
//! let options = ServeOptions { addr: "127.0.0.1:0".parse().unwrap(), ..Default::default() };
//! let server = Server::start(index, options).unwrap();
//! let health = nonrigid_serve::client::get(server.addr(), "/api/health").unwrap();
//! assert_eq!(health.status, 200);
//! ```
//!
//! ```
//! // The limits' defaults: 64 MiB bodies, loopback only.
//! let o = nonrigid_serve::ServeOptions::default();
//! assert_eq!(o.limits.body_bytes, 64 << 20);
//! assert!(o.addr.ip().is_loopback());
//! ```

pub mod api;
pub mod client;

use nonrigid_index::Index;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// Bounds on what one request may cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Largest request body in bytes (`413` beyond).
    pub body_bytes: usize,
    /// Most vertices of an uploaded mesh (`413` beyond).
    pub max_vertices: usize,
    /// Most faces of an uploaded mesh (`413` beyond).
    pub max_faces: usize,
    /// Time limit of one query, from its arrival to its answer (`504` beyond).
    pub query_timeout: Duration,
    /// Queries describing at the same time.
    pub concurrent_describes: usize,
    /// Queries waiting for a describe slot; one more is answered `503`.
    pub queued_describes: usize,
    /// Largest `top` a query may ask for.
    pub max_top: usize,
}

impl Default for Limits {
    /// 64 MiB, 2M vertices, 4M faces, 120 s, one describe per two cores (at least 1), 16 waiting,
    /// top at most 1000.
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Limits {
            body_bytes: 64 << 20,
            max_vertices: 2_000_000,
            max_faces: 4_000_000,
            query_timeout: Duration::from_secs(120),
            concurrent_describes: (cores / 2).max(1),
            queued_describes: 16,
            max_top: 1000,
        }
    }
}

/// How the service runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeOptions {
    /// Address to bind (loopback by default; port 0 picks a free port).
    pub addr: SocketAddr,
    /// The request limits.
    pub limits: Limits,
    /// A folder for rendered thumbnails (created if missing); `None` keeps them in memory only.
    /// Never inside the index folder: `serve` does not write there.
    pub cache_dir: Option<PathBuf>,
}

impl Default for ServeOptions {
    /// `127.0.0.1:8080`, default limits, thumbnails in memory.
    fn default() -> Self {
        ServeOptions {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            limits: Limits::default(),
            cache_dir: None,
        }
    }
}

/// What stops the service from starting.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The index could not be opened.
    #[error("{0}")]
    Index(#[from] nonrigid_index::IndexError),
    /// The address could not be bound, or the runtime could not start.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Options that cannot work (a cache folder inside the index, zero limits).
    #[error("{0}")]
    Invalid(String),
}

fn io_err(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> ServeError {
    move |source| ServeError::Io {
        what: what.into(),
        source,
    }
}

fn check_options(index: &Index, options: &ServeOptions) -> Result<(), ServeError> {
    let l = &options.limits;
    if l.concurrent_describes == 0 || l.body_bytes == 0 || l.max_top == 0 {
        return Err(ServeError::Invalid(
            "concurrent describes, body size and max top must be at least 1".into(),
        ));
    }
    if let Some(c) = &options.cache_dir {
        let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        if canon(c).starts_with(canon(index.dir())) {
            return Err(ServeError::Invalid(format!(
                "the thumbnail cache {} is inside the index folder, which serve never writes",
                c.display()
            )));
        }
    }
    Ok(())
}

/// A running service on its own tokio runtime (tests, examples and the CLI).
pub struct Server {
    addr: SocketAddr,
    runtime: Option<tokio::runtime::Runtime>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    state: Arc<api::AppState>,
}

impl Server {
    /// Binds `options.addr` and starts serving `index` in the background.
    pub fn start(index: Index, options: ServeOptions) -> Result<Server, ServeError> {
        check_options(&index, &options)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .thread_name("nonrigid-serve")
            .build()
            .map_err(io_err("starting the runtime"))?;
        let listener = runtime
            .block_on(tokio::net::TcpListener::bind(options.addr))
            .map_err(io_err(format!("binding {}", options.addr)))?;
        let addr = listener.local_addr().map_err(io_err("local address"))?;
        let state = Arc::new(api::AppState::new(index, options));
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let app = api::router(state.clone());
        runtime.spawn(async move {
            let stop = async move {
                let _ = rx.await;
            };
            if let Err(e) = axum::serve(listener, app)
                .with_graceful_shutdown(stop)
                .await
            {
                tracing::error!("server stopped: {e}");
            }
        });
        Ok(Server {
            addr,
            runtime: Some(runtime),
            shutdown: Some(tx),
            state,
        })
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The shared state (to inspect or saturate the describe queue in tests).
    pub fn state(&self) -> &Arc<api::AppState> {
        &self.state
    }

    /// Stops at once, abandoning requests in flight (a crash, for fault tests).
    pub fn kill(mut self) {
        self.shutdown.take();
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }

    /// Blocks until the process gets Ctrl-C (SIGINT) or SIGTERM, then stops gracefully.
    pub fn wait_for_signal(mut self) {
        if let Some(rt) = &self.runtime {
            rt.block_on(async {
                let ctrl_c = tokio::signal::ctrl_c();
                #[cfg(unix)]
                {
                    let mut term =
                        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                            .expect("SIGTERM handler");
                    tokio::select! {
                        _ = ctrl_c => {},
                        _ = term.recv() => {},
                    }
                }
                #[cfg(not(unix))]
                {
                    let _ = ctrl_c.await;
                }
            });
        }
        tracing::info!("shutting down");
        self.stop();
    }

    fn stop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_secs(5));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Installs the request logger (`RUST_LOG` filters it; `info` by default). Idempotent.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr)
        .try_init();
}

/// `nonrigid serve INDEX`: opens the index, serves it until a signal, logging every request.
pub fn run(index_dir: &Path, options: ServeOptions) -> Result<(), ServeError> {
    init_logging();
    let index = Index::open(index_dir)?;
    let shapes = index.len();
    let server = Server::start(index, options)?;
    tracing::info!(
        "serving {} ({shapes} shapes) on http://{}/",
        index_dir.display(),
        server.addr()
    );
    eprintln!("nonrigid serve: http://{}/", server.addr());
    server.wait_for_signal();
    Ok(())
}

//! The routes, their handlers and the shared state.
//!
//! | route | answer |
//! |---|---|
//! | `GET /` (`/app.js`, `/style.css`) | the web page |
//! | `POST /api/query?run=&top=&format=&ann=&thumbnail=` | the `top` most similar shapes per run |
//! | `GET /api/shapes?offset=&limit=&class=` | one page of the shapes |
//! | `GET /api/shapes/{id}` | one shape |
//! | `GET /api/shapes/{id}/thumbnail.png` | its thumbnail |
//! | `GET /api/shapes/{id}/mesh` | its mesh as JSON (flat positions and triangles) |
//! | `GET /api/classes` | the classes and their sizes |
//! | `GET /api/runs` | the runs and the default one |
//! | `GET /api/health` | status and what the index holds |
//! | `GET /api/openapi.json` | the OpenAPI 3 description |
//! | `GET /report` | the track report the index links, if any |
//!
//! Errors are JSON `{"error": message}` with `400` (bad parameter, malformed mesh: the parser's
//! message), `404` (unknown id or route), `405` (wrong method), `413` (body or mesh too large),
//! `503` + `Retry-After` (describe queue full), `504` (time limit) or `500`.

use crate::{Limits, ServeOptions};
use axum::body::Bytes;
use axum::extract::{
    DefaultBodyLimit, FromRequest, Multipart, Path as UrlPath, Query, Request, State,
};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use base64::Engine;
use nonrigid_index::Index;
use nonrigid_mesh::io::MeshFormat;
use nonrigid_mesh::TriMesh;
use serde::Deserialize;
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

const INDEX_HTML: &str = include_str!("../web/index.html");
const APP_JS: &str = include_str!("../web/app.js");
const STYLE_CSS: &str = include_str!("../web/style.css");
const OPENAPI_JSON: &str = include_str!("../web/openapi.json");

/// What every handler shares: the index, the limits, the describe slots, the thumbnail cache.
pub struct AppState {
    index: Arc<Index>,
    limits: Limits,
    cache_dir: Option<PathBuf>,
    /// Shape id -> position in the manifest.
    by_id: HashMap<usize, usize>,
    /// Slots of queries describing now.
    workers: Arc<Semaphore>,
    /// Slots of queries describing or waiting to (workers + queue).
    admitted: Arc<Semaphore>,
    thumbnails: Mutex<HashMap<usize, Arc<Vec<u8>>>>,
    started: Instant,
}

impl AppState {
    /// The state of a service over `index`.
    pub fn new(index: Index, options: ServeOptions) -> AppState {
        let by_id = index
            .manifest
            .shapes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id, i))
            .collect();
        let l = &options.limits;
        AppState {
            workers: Arc::new(Semaphore::new(l.concurrent_describes)),
            admitted: Arc::new(Semaphore::new(l.concurrent_describes + l.queued_describes)),
            index: Arc::new(index),
            limits: options.limits,
            cache_dir: options.cache_dir,
            by_id,
            thumbnails: Mutex::new(HashMap::new()),
            started: Instant::now(),
        }
    }

    /// Takes every admission slot, so that queries are answered `503` until the permits are
    /// dropped (tests and drills of the overload path).
    pub fn saturate(&self) -> Vec<OwnedSemaphorePermit> {
        let mut held = Vec::new();
        while let Ok(p) = self.admitted.clone().try_acquire_owned() {
            held.push(p);
        }
        held
    }

    /// Queries admitted now (describing or waiting).
    pub fn queries_in_flight(&self) -> usize {
        let l = &self.limits;
        l.concurrent_describes + l.queued_describes - self.admitted.available_permits()
    }

    fn shape(&self, id: &str) -> Result<&nonrigid_index::manifest::ShapeEntry, ApiError> {
        id.parse::<usize>()
            .ok()
            .and_then(|n| self.by_id.get(&n))
            .map(|&i| &self.index.manifest.shapes[i])
            .ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no shape with id {id:?}")))
    }
}

/// An error answer: a status and a message, as `{"error": message}`.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    message: String,
    retry_after_s: Option<u64>,
}

impl ApiError {
    fn new(status: StatusCode, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            message: message.into(),
            retry_after_s: None,
        }
    }
    fn bad(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut r = (self.status, Json(json!({ "error": self.message }))).into_response();
        if let Some(s) = self.retry_after_s {
            r.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        r
    }
}

/// The service's routes over `state`.
pub fn router(state: Arc<AppState>) -> Router {
    let limit = state.limits.body_bytes;
    Router::new()
        .route("/", get(|| async { Html(INDEX_HTML) }))
        .route(
            "/app.js",
            get(|| async { static_text("text/javascript; charset=utf-8", APP_JS) }),
        )
        .route(
            "/style.css",
            get(|| async { static_text("text/css; charset=utf-8", STYLE_CSS) }),
        )
        .route(
            "/api/openapi.json",
            get(|| async { static_text("application/json", OPENAPI_JSON) }),
        )
        .route("/api/health", get(health))
        .route("/api/runs", get(runs))
        .route("/api/classes", get(classes))
        .route("/api/shapes", get(shapes))
        .route("/api/shapes/{id}", get(shape))
        .route("/api/shapes/{id}/thumbnail.png", get(thumbnail))
        .route("/api/shapes/{id}/mesh", get(mesh))
        .route("/api/query", post(query))
        .route("/report", get(report))
        .fallback(|| async { ApiError::new(StatusCode::NOT_FOUND, "no such route") })
        .layer(DefaultBodyLimit::max(limit))
        .layer(middleware::from_fn(log_request))
        .with_state(state)
}

fn static_text(content_type: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, content_type)], body).into_response()
}

async fn log_request(req: Request, next: Next) -> Response {
    let method = req.method().clone();
    let path = req.uri().path().to_string();
    let start = Instant::now();
    let response = next.run(req).await;
    tracing::info!(
        %method,
        %path,
        status = response.status().as_u16(),
        ms = format_args!("{:.2}", start.elapsed().as_secs_f64() * 1e3),
        "request"
    );
    response
}

fn shape_json(s: &nonrigid_index::manifest::ShapeEntry) -> Value {
    json!({
        "id": s.id,
        "name": s.name,
        "file": Path::new(&s.file).file_name().map(|f| f.to_string_lossy().into_owned()),
        "class": s.class,
        "vertices": s.vertices,
        "faces": s.faces,
        "watertight": s.watertight,
        "has_mesh": s.mesh.is_some(),
        "thumbnail": format!("/api/shapes/{}/thumbnail.png", s.id),
    })
}

fn report_path(index: &Index) -> Option<PathBuf> {
    let rel = index.manifest.track_report.as_ref()?;
    let p = Path::new(rel);
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        index.dir().join(p)
    };
    p.is_file().then_some(p)
}

async fn health(State(st): State<Arc<AppState>>) -> Json<Value> {
    let m = &st.index.manifest;
    Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "shapes": st.index.len(),
        "runs": st.index.runs(),
        "default_run": st.index.default_run(),
        "source": m.source,
        "track_report": report_path(&st.index).map(|_| "/report"),
        "uptime_s": st.started.elapsed().as_secs_f64(),
        "queries_in_flight": st.queries_in_flight(),
        "limits": {
            "body_bytes": st.limits.body_bytes,
            "max_vertices": st.limits.max_vertices,
            "max_faces": st.limits.max_faces,
            "query_timeout_s": st.limits.query_timeout.as_secs_f64(),
            "concurrent_describes": st.limits.concurrent_describes,
            "queued_describes": st.limits.queued_describes,
            "max_top": st.limits.max_top,
        },
    }))
}

async fn runs(State(st): State<Arc<AppState>>) -> Json<Value> {
    let runs: Vec<Value> = st
        .index
        .manifest
        .runs
        .iter()
        .map(|r| {
            json!({
                "name": r.name,
                "family": r.family,
                "distance": r.distance,
                "dim": r.dim,
                "ann": r.ann.is_some(),
            })
        })
        .collect();
    Json(json!({ "default": st.index.default_run(), "runs": runs }))
}

async fn classes(State(st): State<Arc<AppState>>) -> Json<Value> {
    let mut counts: BTreeMap<Option<&str>, usize> = BTreeMap::new();
    for s in &st.index.manifest.shapes {
        *counts.entry(s.class.as_deref()).or_default() += 1;
    }
    let classes: Vec<Value> = counts
        .into_iter()
        .map(|(name, count)| json!({ "name": name, "count": count }))
        .collect();
    Json(json!({ "classes": classes }))
}

/// `GET /api/shapes` parameters.
#[derive(Debug, Deserialize)]
pub struct PageParams {
    /// First shape of the page (default 0).
    pub offset: Option<usize>,
    /// Shapes per page (default 50, at most 1000).
    pub limit: Option<usize>,
    /// Only this class.
    pub class: Option<String>,
}

async fn shapes(
    State(st): State<Arc<AppState>>,
    Query(p): Query<PageParams>,
) -> Result<Json<Value>, ApiError> {
    let offset = p.offset.unwrap_or(0);
    let limit = p.limit.unwrap_or(50);
    if limit == 0 || limit > 1000 {
        return Err(ApiError::bad(format!("limit {limit}: need 1 to 1000")));
    }
    let matching: Vec<_> = st
        .index
        .manifest
        .shapes
        .iter()
        .filter(|s| p.class.is_none() || s.class == p.class)
        .collect();
    let page: Vec<Value> = matching
        .iter()
        .skip(offset)
        .take(limit)
        .map(|s| shape_json(s))
        .collect();
    Ok(Json(json!({
        "total": matching.len(),
        "offset": offset,
        "limit": limit,
        "shapes": page,
    })))
}

async fn shape(
    State(st): State<Arc<AppState>>,
    UrlPath(id): UrlPath<String>,
) -> Result<Json<Value>, ApiError> {
    Ok(Json(shape_json(st.shape(&id)?)))
}

fn read_member(
    st: &AppState,
    s: &nonrigid_index::manifest::ShapeEntry,
) -> Result<TriMesh, ApiError> {
    let rel = s.mesh.as_ref().ok_or_else(|| {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("shape {}: the index was built without mesh copies", s.id),
        )
    })?;
    nonrigid_mesh::io::read_mesh(&st.index.dir().join(rel)).map_err(|e| {
        ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("shape {}: {e}", s.id),
        )
    })
}

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f).await.map_err(|e| {
        ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("internal error: {e}"),
        )
    })?
}

fn png_response(bytes: Arc<Vec<u8>>) -> Response {
    (
        [
            (header::CONTENT_TYPE, "image/png"),
            (header::CACHE_CONTROL, "max-age=3600"),
        ],
        bytes.as_ref().clone(),
    )
        .into_response()
}

async fn thumbnail(
    State(st): State<Arc<AppState>>,
    UrlPath(id): UrlPath<String>,
) -> Result<Response, ApiError> {
    let s = st.shape(&id)?;
    let sid = s.id;
    if let Some(t) = st.thumbnails.lock().unwrap().get(&sid) {
        return Ok(png_response(t.clone()));
    }
    let state = st.clone();
    let png = blocking(move || {
        let s = state.shape(&sid.to_string())?;
        let disk = state
            .cache_dir
            .as_ref()
            .map(|d| d.join("thumbnails").join(format!("{}-256.png", s.hash)));
        if let Some(bytes) = disk.as_ref().and_then(|p| std::fs::read(p).ok()) {
            return Ok(bytes);
        }
        let mesh = read_member(&state, s)?;
        let png = render_thumbnail(&mesh).map_err(|e| {
            ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                format!("shape {sid}: {e}"),
            )
        })?;
        if let Some(p) = disk {
            // Best effort: a cache that cannot be written only costs renders.
            let tmp = p.with_extension("tmp");
            let written = p
                .parent()
                .map_or(Ok(()), std::fs::create_dir_all)
                .and_then(|_| std::fs::write(&tmp, &png))
                .and_then(|_| std::fs::rename(&tmp, &p));
            if let Err(e) = written {
                tracing::warn!("thumbnail cache {}: {e}", p.display());
            }
        }
        Ok(png)
    })
    .await?;
    let png = Arc::new(png);
    st.thumbnails.lock().unwrap().insert(sid, png.clone());
    Ok(png_response(png))
}

fn render_thumbnail(mesh: &TriMesh) -> Result<Vec<u8>, nonrigid_render::RenderError> {
    nonrigid_render::thumbnail_png(mesh, &nonrigid_render::ThumbnailOptions::default())
}

async fn mesh(
    State(st): State<Arc<AppState>>,
    UrlPath(id): UrlPath<String>,
) -> Result<Json<Value>, ApiError> {
    let sid = st.shape(&id)?.id;
    let state = st.clone();
    blocking(move || {
        let s = state.shape(&sid.to_string())?;
        let m = read_member(&state, s)?;
        let positions: Vec<f32> = m
            .positions
            .iter()
            .flat_map(|p| p.map(|x| x as f32))
            .collect();
        let triangles: Vec<u32> = m.triangles.iter().flatten().copied().collect();
        Ok(Json(json!({
            "id": sid,
            "vertices": m.num_vertices(),
            "faces": m.num_faces(),
            "positions": positions,
            "triangles": triangles,
        })))
    })
    .await
}

async fn report(State(st): State<Arc<AppState>>) -> Result<Response, ApiError> {
    let path = report_path(&st.index)
        .ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, "the index links no track report"))?;
    let bytes = blocking(move || {
        std::fs::read(&path).map_err(|e| {
            ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                format!("track report: {e}"),
            )
        })
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "text/html; charset=utf-8")], bytes).into_response())
}

/// `POST /api/query` parameters.
#[derive(Debug, Deserialize)]
pub struct QueryParams {
    /// Runs, comma-separated, or `all` (default: the index's default run).
    pub run: Option<String>,
    /// Results per run (default 10).
    pub top: Option<usize>,
    /// The upload's format: `off`, `obj`, `ply` or `stl` (default: from the multipart file
    /// name, else sniffed from the content).
    pub format: Option<String>,
    /// Search through the approximate graph when the run has one (default false: exact).
    pub ann: Option<bool>,
    /// Include the query's thumbnail as base64 PNG (default true).
    pub thumbnail: Option<bool>,
}

/// The upload: its bytes and a format hint.
struct Upload {
    bytes: Bytes,
    name: String,
    format: Option<MeshFormat>,
}

async fn read_upload(
    st: &Arc<AppState>,
    req: Request,
    format: Option<MeshFormat>,
) -> Result<Upload, ApiError> {
    let multipart = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"));
    if !multipart {
        let bytes = Bytes::from_request(req, st)
            .await
            .map_err(|e| ApiError::new(e.status(), e.body_text()))?;
        return Ok(Upload {
            bytes,
            name: "upload".into(),
            format,
        });
    }
    let mut form = Multipart::from_request(req, st)
        .await
        .map_err(|e| ApiError::new(e.status(), e.body_text()))?;
    while let Some(field) = form
        .next_field()
        .await
        .map_err(|e| ApiError::new(e.status(), e.body_text()))?
    {
        let Some(file_name) = field.file_name().map(str::to_string) else {
            continue;
        };
        let bytes = field
            .bytes()
            .await
            .map_err(|e| ApiError::new(e.status(), e.body_text()))?;
        // Only the name's extension is used, as a format hint; nothing is opened by name.
        let from_name = MeshFormat::from_path(Path::new(&file_name)).0;
        return Ok(Upload {
            bytes,
            name: Path::new(&file_name)
                .file_name()
                .map_or("upload".into(), |f| f.to_string_lossy().into_owned()),
            format: format.or(from_name),
        });
    }
    Err(ApiError::bad("the multipart form has no file field"))
}

async fn query(
    State(st): State<Arc<AppState>>,
    Query(q): Query<QueryParams>,
    req: Request,
) -> Result<Json<Value>, ApiError> {
    let start = Instant::now();
    let deadline = tokio::time::Instant::now() + st.limits.query_timeout;
    let runs: Vec<String> = match q.run.as_deref() {
        None | Some("") => vec![st
            .index
            .default_run()
            .ok_or_else(|| ApiError::bad("the index has no run"))?
            .to_string()],
        Some("all") => st.index.runs().iter().map(|r| r.to_string()).collect(),
        Some(list) => list.split(',').map(|r| r.trim().to_string()).collect(),
    };
    let known = st.index.runs();
    if let Some(bad) = runs.iter().find(|r| !known.contains(&r.as_str())) {
        return Err(ApiError::bad(format!(
            "the index has no run {bad:?} (it has {})",
            known.join(", ")
        )));
    }
    let top = q.top.unwrap_or(10);
    if top == 0 || top > st.limits.max_top {
        return Err(ApiError::bad(format!(
            "top {top}: need 1 to {}",
            st.limits.max_top
        )));
    }
    let format = match q.format.as_deref() {
        None | Some("") => None,
        Some(f) => Some(
            MeshFormat::from_extension(f)
                .ok_or_else(|| ApiError::bad(format!("format {f:?}: need off, obj, ply or stl")))?,
        ),
    };
    let busy = || ApiError {
        status: StatusCode::SERVICE_UNAVAILABLE,
        message: "the server is busy: every describe slot and queue place is taken".into(),
        retry_after_s: Some(1),
    };
    let admitted = st
        .admitted
        .clone()
        .try_acquire_owned()
        .map_err(|_| busy())?;
    let upload = read_upload(&st, req, format).await?;
    let timed_out = || {
        ApiError::new(
            StatusCode::GATEWAY_TIMEOUT,
            format!(
                "the query ran past the time limit of {} s",
                st.limits.query_timeout.as_secs_f64()
            ),
        )
    };
    let worker = tokio::time::timeout_at(deadline, st.workers.clone().acquire_owned())
        .await
        .map_err(|_| timed_out())?
        .map_err(|_| busy())?;
    let cancelled = Arc::new(AtomicBool::new(false));
    let job = {
        let st = st.clone();
        let cancelled = cancelled.clone();
        let thumbnail = q.thumbnail.unwrap_or(true);
        let ann = q.ann.unwrap_or(false);
        tokio::task::spawn_blocking(move || {
            // The slots are held until the work ends, even when the client has given up.
            let _slots = (admitted, worker);
            run_query(&st, upload, &runs, top, ann, thumbnail, &cancelled)
        })
    };
    let answer = match tokio::time::timeout_at(deadline, job).await {
        Err(_) => {
            cancelled.store(true, Ordering::Relaxed);
            return Err(timed_out());
        }
        Ok(Err(e)) => {
            return Err(ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                format!("internal error while describing: {e}"),
            ))
        }
        Ok(Ok(r)) => r?,
    };
    let mut answer = answer;
    answer["elapsed_ms"] = json!(start.elapsed().as_secs_f64() * 1e3);
    Ok(Json(answer))
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn run_query(
    st: &AppState,
    upload: Upload,
    runs: &[String],
    top: usize,
    ann: bool,
    thumbnail: bool,
    cancelled: &AtomicBool,
) -> Result<Value, ApiError> {
    let t = Instant::now();
    let mesh = nonrigid_mesh::io::read_mesh_from_bytes(
        &upload.bytes,
        upload.format,
        Path::new(&upload.name),
    )
    .map_err(|e| ApiError::bad(e.to_string()))?;
    drop(upload.bytes);
    let l = &st.limits;
    if mesh.num_vertices() > l.max_vertices || mesh.num_faces() > l.max_faces {
        return Err(ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "{}: {} vertices and {} faces; this server takes at most {} and {}",
                upload.name,
                mesh.num_vertices(),
                mesh.num_faces(),
                l.max_vertices,
                l.max_faces
            ),
        ));
    }
    nonrigid_mesh::check::usable(&mesh)
        .map_err(|reason| ApiError::bad(format!("{}: {reason}", upload.name)))?;
    let parse_ms = ms(t);
    let mut per_run = Vec::new();
    let meshes = std::slice::from_ref(&mesh);
    for run in runs {
        if cancelled.load(Ordering::Relaxed) {
            return Err(ApiError::new(StatusCode::GATEWAY_TIMEOUT, "time limit"));
        }
        let t = Instant::now();
        let desc = st.index.describe(run, meshes).map_err(index_error)?;
        let describe_ms = ms(t);
        let t = Instant::now();
        let hits = st
            .index
            .search(run, &desc[0], top, ann)
            .map_err(index_error)?;
        let search_ms = ms(t);
        let results: Vec<Value> = hits
            .iter()
            .enumerate()
            .map(|(rank, h)| {
                let s = &st.index.manifest.shapes[h.shape];
                json!({
                    "rank": rank + 1,
                    "id": s.id,
                    "name": s.name,
                    "class": s.class,
                    "dissimilarity": h.dissimilarity,
                    "thumbnail": format!("/api/shapes/{}/thumbnail.png", s.id),
                })
            })
            .collect();
        per_run.push(json!({
            "run": run,
            "describe_ms": describe_ms,
            "search_ms": search_ms,
            "results": results,
        }));
    }
    let thumb = if thumbnail {
        render_thumbnail(&mesh)
            .ok()
            .map(|png| base64::engine::general_purpose::STANDARD.encode(png))
    } else {
        None
    };
    Ok(json!({
        "query": {
            "name": upload.name,
            "vertices": mesh.num_vertices(),
            "faces": mesh.num_faces(),
            "parse_ms": parse_ms,
            "thumbnail_png_base64": thumb,
        },
        "top": top,
        "runs": per_run,
    }))
}

fn index_error(e: nonrigid_index::IndexError) -> ApiError {
    if e.is_bad_input() {
        ApiError::bad(e.to_string())
    } else {
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())
    }
}

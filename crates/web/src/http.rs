//! The HTTP side (tiny_http, a few blocking worker threads): the embedded page, the JSON
//! API, the Server-Sent Events streams (each on a thread of its own, so a page that
//! stays open holds no worker) and `/metrics`. Routes and shapes: docs/interfaces.md,
//! "The live view".

use crate::store::Store;
use crate::{Acker, WebError};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;
use tiny_http::{Header, Method, Request, Response, Server};

/// Worker threads answering requests (event streams get threads of their own).
const WORKERS: usize = 4;
/// A comment line on an idle event stream this often keeps proxies from closing it
/// and finds a page that went away.
const KEEPALIVE: Duration = Duration::from_secs(10);
/// A trend query without `since`: the last ten minutes.
const DEFAULT_WINDOW_MS: u64 = 600_000;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const APP_CSS: &str = include_str!("../assets/app.css");

/// The server: bound, with its workers running until `stop` is set.
pub struct Http {
    pub addr: SocketAddr,
    pub threads: Vec<JoinHandle<()>>,
}

/// What a worker needs.
struct Ctx {
    store: Arc<Store>,
    acker: Acker,
    stop: Arc<AtomicBool>,
}

/// Binds `listen` and starts the workers.
pub fn serve(
    listen: &str,
    store: Arc<Store>,
    acker: Acker,
    stop: Arc<AtomicBool>,
) -> Result<Http, WebError> {
    let server =
        Server::http(listen).map_err(|e| WebError::Listen(listen.into(), e.to_string()))?;
    let addr = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| WebError::Listen(listen.into(), "not an IP address".into()))?;
    let server = Arc::new(server);
    let ctx = Arc::new(Ctx { store, acker, stop });
    let mut threads = Vec::new();
    for i in 0..WORKERS {
        let (server, ctx) = (Arc::clone(&server), Arc::clone(&ctx));
        threads.push(
            std::thread::Builder::new()
                .name(format!("web-http-{i}"))
                .spawn(move || {
                    while !ctx.stop.load(Ordering::Relaxed) {
                        match server.recv_timeout(Duration::from_millis(100)) {
                            Ok(Some(rq)) => handle(&ctx, rq),
                            Ok(None) => {}
                            Err(e) => tracing::warn!("receiving a request: {e}"),
                        }
                    }
                })
                .map_err(|e| WebError::Io("starting an HTTP worker".into(), e))?,
        );
    }
    Ok(Http { addr, threads })
}

fn header(k: &str, v: &str) -> Header {
    Header::from_bytes(k.as_bytes(), v.as_bytes()).expect("static header names and values")
}

fn json_response(status: u16, v: &impl serde::Serialize) -> Response<std::io::Cursor<Vec<u8>>> {
    let body = serde_json::to_vec(v).unwrap_or_else(|_| b"null".to_vec());
    Response::from_data(body)
        .with_status_code(status)
        .with_header(header("Content-Type", "application/json"))
        .with_header(header("Cache-Control", "no-store"))
}

fn error(status: u16, msg: impl Into<String>) -> Response<std::io::Cursor<Vec<u8>>> {
    json_response(status, &serde_json::json!({"error": msg.into()}))
}

fn asset(body: &'static str, kind: &str) -> Response<std::io::Cursor<Vec<u8>>> {
    Response::from_data(body.as_bytes().to_vec())
        .with_header(header("Content-Type", kind))
        .with_header(header("Cache-Control", "no-cache"))
}

/// The value of `key` in a query string, percent-decoded (a page encodes the `/` of an
/// id as `%2F`).
fn query(q: &str, key: &str) -> Option<String> {
    q.split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == key)
        .map(|(_, v)| percent_decode(v))
}

/// `%XX` escapes and `+` (a space) decoded; a malformed escape is kept as it is.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match b[i] {
            b'%' => {
                match (
                    b.get(i + 1).and_then(|&c| hex(c)),
                    b.get(i + 2).and_then(|&c| hex(c)),
                ) {
                    (Some(h), Some(l)) => {
                        out.push((h * 16 + l) as u8);
                        i += 3;
                        continue;
                    }
                    _ => out.push(b'%'),
                }
            }
            b'+' => out.push(b' '),
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn handle(ctx: &Ctx, rq: Request) {
    let url = rq.url().to_string();
    let (path, q) = url.split_once('?').unwrap_or((url.as_str(), ""));
    let method = rq.method().clone();
    let peer = rq.remote_addr().copied();
    let r = match (&method, path) {
        (Method::Get, "/") | (Method::Get, "/index.html") => {
            asset(INDEX_HTML, "text/html; charset=utf-8")
        }
        (Method::Get, "/app.js") => asset(APP_JS, "text/javascript; charset=utf-8"),
        (Method::Get, "/app.css") => asset(APP_CSS, "text/css; charset=utf-8"),
        (Method::Get, "/metrics") => {
            let text = ctx
                .store
                .metrics
                .encode(ctx.store.clients(), ctx.store.buckets());
            Response::from_data(text.into_bytes()).with_header(header(
                "Content-Type",
                "application/openmetrics-text; version=1.0.0; charset=utf-8",
            ))
        }
        (Method::Get, "/api/machines") => json_response(200, &ctx.store.machines()),
        (Method::Get, "/api/info") => json_response(
            200,
            &serde_json::json!({
                "version": env!("CARGO_PKG_VERSION"),
                "source": ctx.acker.source(),
                "acknowledge": ctx.acker.allowed_for(peer),
            }),
        ),
        (Method::Get, "/api/events") => {
            let machine = query(q, "machine");
            let rx = ctx.store.subscribe(machine);
            let stop = Arc::clone(&ctx.stop);
            let spawned = std::thread::Builder::new()
                .name("web-sse".into())
                .spawn(move || stream(rq, &rx, &stop));
            if let Err(e) = spawned {
                tracing::warn!("an event stream could not start: {e}");
            }
            return;
        }
        (m, p) if p.starts_with("/api/machines/") => machine_route(ctx, m, p, q, peer),
        _ => error(404, format!("no such page: {path}")),
    };
    if let Err(e) = rq.respond(r) {
        tracing::debug!("answering {path}: {e}");
    }
}

/// `/api/machines/{id}[/trend|/alarms|/ack]`; `id` is `site/host/machine` or a machine
/// name only one site and host has.
fn machine_route(
    ctx: &Ctx,
    m: &Method,
    path: &str,
    q: &str,
    peer: Option<SocketAddr>,
) -> Response<std::io::Cursor<Vec<u8>>> {
    let rest = &path["/api/machines/".len()..];
    let (id, action) = match rest.rsplit_once('/') {
        Some((id, a @ ("trend" | "alarms" | "ack"))) => (id, a),
        _ => (rest, ""),
    };
    let Some(k) = ctx.store.resolve(id) else {
        return error(
            404,
            format!(
                "no machine {id:?} (ids are SITE/HOST/MACHINE, or a machine name only one host has)"
            ),
        );
    };
    match (m, action) {
        (Method::Get, "") => match ctx
            .store
            .machines()
            .into_iter()
            .find(|v| v.id == k.to_string())
        {
            Some(v) => json_response(200, &v),
            None => error(404, format!("no machine {id:?}")),
        },
        (Method::Get, "trend") => {
            let since = match query(q, "since").as_deref() {
                None => gearwatch_fleet::records::unix_ns() / 1_000_000 - DEFAULT_WINDOW_MS,
                Some(s) => match s.parse::<u64>() {
                    Ok(v) => v,
                    Err(_) => {
                        return error(
                            400,
                            format!("since={s:?}: expected milliseconds since the Unix epoch"),
                        );
                    }
                },
            };
            json_response(200, &ctx.store.trend_since(&k, since))
        }
        (Method::Get, "alarms") => json_response(200, &ctx.store.alarms(&k)),
        (Method::Post, "ack") => match ctx.acker.acknowledge(&k, peer) {
            Ok(v) => json_response(200, &v),
            Err(WebError::Forbidden(why)) => error(403, why),
            Err(e) => error(502, e.to_string()),
        },
        _ => error(405, format!("{m} is not allowed on {path}")),
    }
}

/// Writes an event stream until the page goes away or the server stops.
fn stream(rq: Request, rx: &std::sync::mpsc::Receiver<Arc<str>>, stop: &AtomicBool) {
    let mut w = rq.into_writer();
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
                Connection: close\r\nX-Accel-Buffering: no\r\n\r\nretry: 1000\n\n";
    if w.write_all(head.as_bytes())
        .and_then(|_| w.flush())
        .is_err()
    {
        return;
    }
    let mut quiet_since = std::time::Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let msg: Arc<str> = match rx.recv_timeout(Duration::from_millis(250)) {
            Ok(m) => m,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if quiet_since.elapsed() < KEEPALIVE {
                    continue;
                }
                Arc::from(": keep-alive\n\n")
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return,
        };
        quiet_since = std::time::Instant::now();
        // Everything waiting goes out in one write.
        let mut buf = String::from(&*msg);
        for m in rx.try_iter().take(512) {
            buf.push_str(&m);
        }
        if w.write_all(buf.as_bytes()).and_then(|_| w.flush()).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_values_are_percent_decoded() {
        assert_eq!(
            query("machine=s%2Fh%2Fm1&x=1", "machine").as_deref(),
            Some("s/h/m1")
        );
        assert_eq!(query("a=1&since=42", "since").as_deref(), Some("42"));
        assert_eq!(query("a=1", "since"), None);
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%zz+a"), "%zz a");
    }
}

//! `place --serve`: a page on 127.0.0.1 to choose the keyframe, drag the rectangle, click the
//! object's origin and heading and a known length, preview, and save — through the same
//! placement and writing as the flags.
//!
//! Routes: `GET /` the page; `GET /api/state` keyframes, picture size, object and the flags
//! given; `GET /keyframes/NNNNNN.png`; `POST /api/preview` and `POST /api/save` with a placement
//! (JSON below), answering the report and the equivalent flags, or `{"error"}`;
//! `GET /preview.png` the last preview.

use std::io::{Read, Write};
use std::path::Path;

use markerless_image::encode_png;
use markerless_studio::{KnownLength, MapFolder, PlaceRequest, StudioMap};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use tiny_http::{Header, Method, Request, Response, Server};

use super::{Args, Placed};

const PAGE: &str = include_str!("page.html");

/// A placement as the page sends it: the flags' values (pixels, metres, degrees).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Choice {
    keyframe: u32,
    rect: [f64; 4],
    at: Option<[f64; 2]>,
    toward: Option<[f64; 2]>,
    known_length: Option<[f64; 5]>,
    rotate: f64,
}

impl Choice {
    fn request(&self, object: &Path) -> PlaceRequest {
        let pixel = |p: [f64; 2]| Vector2::new(p[0], p[1]);
        PlaceRequest {
            keyframe: self.keyframe,
            rect: self.rect,
            object: object.to_owned(),
            at: self.at.map(pixel),
            toward: self.toward.map(pixel),
            known_length: self.known_length.map(|[u1, v1, u2, v2, metres]| KnownLength {
                from: Vector2::new(u1, v1),
                to: Vector2::new(u2, v2),
                metres,
            }),
            rotate_deg: self.rotate,
        }
    }

    /// The `place` flags that do the same (numbers in shortest round-trip form).
    fn flags(&self) -> String {
        let list = |v: &[f64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
        let mut out = format!("--keyframe {} --rect {}", self.keyframe, list(&self.rect));
        for (flag, value) in [("--at", self.at), ("--toward", self.toward)] {
            if let Some(p) = value {
                out += &format!(" {flag} {}", list(&p));
            }
        }
        if let Some(k) = self.known_length {
            out += &format!(" --known-length {}", list(&k));
        }
        if self.rotate != 0.0 {
            out += &format!(" --rotate {}", self.rotate);
        }
        out
    }
}

/// What `/api/state` tells the page.
#[derive(Serialize)]
struct State<'a> {
    keyframes: Vec<u32>,
    width: u32,
    height: u32,
    object: &'a Path,
    metric: bool,
    given: Option<Choice>,
}

/// Serves until the process is stopped.
pub fn serve(args: &Args, object: &Path) -> anyhow::Result<()> {
    let folder = MapFolder::at(&args.map);
    let mut map = folder.load()?;
    let camera = map.tv_camera()?.clone();
    markerless_studio::composite::load_object(object)?;
    let server = Server::http(("127.0.0.1", args.port)).map_err(|e| {
        anyhow::anyhow!("--port {}: cannot listen on 127.0.0.1: {e}; pass another port", args.port)
    })?;
    let port = server.server_addr().to_ip().map_or(args.port, |a| a.port());
    eprintln!("serving http://127.0.0.1:{port}/ for {} (Ctrl-C to stop)", args.map.display());
    let given = args.keyframe.zip(args.rect).map(|(keyframe, rect)| Choice {
        keyframe,
        rect,
        at: args.at,
        toward: args.toward,
        known_length: args.known_length,
        rotate: args.rotate,
    });
    let preview_path = args.preview.clone().unwrap_or_else(|| args.map.join("preview.png"));
    let mut last_preview: Option<Vec<u8>> = None;
    for mut request in server.incoming_requests() {
        let url = request.url().split('?').next().unwrap_or("").to_owned();
        let answer = match (request.method(), url.as_str()) {
            (Method::Get, "/") => html(PAGE),
            (Method::Get, "/api/state") => {
                let state = State {
                    keyframes: map.tv.frames.iter().map(|f| f.index).collect(),
                    width: camera.width(),
                    height: camera.height(),
                    object,
                    metric: map.metres_per_unit.is_some(),
                    given: given.clone(),
                };
                json(200, &serde_json::to_value(&state)?)
            }
            (Method::Get, "/favicon.ico") => Response::from_data(Vec::new()).with_status_code(204),
            (Method::Get, "/preview.png") => match &last_preview {
                Some(bytes) => png(bytes.clone()),
                None => text(404, "no preview yet"),
            },
            (Method::Get, path) if path.starts_with("/keyframes/") => keyframe(&folder, &map, path),
            (Method::Post, "/api/preview" | "/api/save") => {
                let save = url == "/api/save";
                match choice(&mut request).and_then(|c| {
                    let placed = Placed::new(&map, &c.request(object), args.seed)?;
                    Ok((c, placed))
                }) {
                    Ok((c, placed)) => {
                        let written = if save { placed.save(&folder, &preview_path) } else { Ok(()) };
                        match written {
                            Ok(()) => {
                                last_preview = Some(encode_png(&placed.preview));
                                if save {
                                    // What was written reloads to exactly this map.
                                    map = placed.map.clone();
                                    // A closed terminal must not stop the server.
                                    let _ = writeln!(
                                        std::io::stderr(),
                                        "saved {}: {}",
                                        folder.json_file().display(),
                                        c.flags()
                                    );
                                }
                                let body = serde_json::json!({
                                    "saved": save,
                                    "report": placed.report,
                                    "flags": c.flags(),
                                    "preview": "/preview.png",
                                });
                                json(200, &body)
                            }
                            Err(e) => json(500, &serde_json::json!({ "error": format!("{e:#}") })),
                        }
                    }
                    Err(e) => json(422, &serde_json::json!({ "error": format!("{e:#}") })),
                }
            }
            _ => text(404, "not found"),
        };
        // A browser that went away is not an error of the server.
        let _ = request.respond(answer);
    }
    Ok(())
}

fn choice(request: &mut Request) -> anyhow::Result<Choice> {
    let mut body = String::new();
    request.as_reader().take(1 << 20).read_to_string(&mut body)?;
    serde_json::from_str(&body)
        .map_err(|e| anyhow::anyhow!("the page sent a placement that does not parse: {e}"))
}

fn keyframe(folder: &MapFolder, map: &StudioMap, path: &str) -> Answer {
    let name = path.trim_start_matches("/keyframes/").trim_end_matches(".png");
    let frame = name.parse::<u32>().ok().filter(|k| map.tv.frames.iter().any(|f| f.index == *k));
    match frame.map(|k| std::fs::read(folder.keyframe_image_file(k))) {
        Some(Ok(bytes)) => png(bytes),
        _ => text(404, "no such keyframe"),
    }
}

type Answer = Response<std::io::Cursor<Vec<u8>>>;

fn with_type(response: Answer, content_type: &str) -> Answer {
    response.with_header(Header::from_bytes("Content-Type", content_type).expect("a valid header"))
}

fn html(page: &str) -> Answer {
    with_type(Response::from_data(page.as_bytes().to_vec()), "text/html; charset=utf-8")
}

fn png(bytes: Vec<u8>) -> Answer {
    with_type(Response::from_data(bytes), "image/png")
        .with_header(Header::from_bytes("Cache-Control", "no-store").expect("a valid header"))
}

fn json(status: u16, value: &serde_json::Value) -> Answer {
    with_type(
        Response::from_data(value.to_string().into_bytes()).with_status_code(status),
        "application/json",
    )
}

fn text(status: u16, message: &str) -> Answer {
    with_type(Response::from_data(message.as_bytes().to_vec()).with_status_code(status), "text/plain")
}

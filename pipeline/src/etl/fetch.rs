//! The fetch stage of track generation: download public sources into a cache, or take them
//! from a local mirror when offline.
//!
//! - the cache keeps a manifest (`manifest.json`: URL, ETag, Last-Modified, size, SHA-256);
//!   a cached file is revalidated with If-None-Match / If-Modified-Since (304 keeps it);
//! - a download goes to `NAME.part` and is renamed only when complete and verified, so no
//!   partial file ever stands under the final name; an interrupted download resumes with a
//!   Range request;
//! - transient failures (connection, 5xx, a body shorter than announced) are retried with
//!   exponential backoff; 4xx fail at once;
//! - an expected SHA-256 is checked; a mismatch deletes the download;
//! - with a mirror (`--mirror DIR` / `TORPA_MIRROR`) a source is read from `DIR/NAME`, and the
//!   network is not touched.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// A file to fetch: where from, under which name, and (when known) its checksum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Source {
    pub url: String,
    /// Path relative to the cache or mirror, e.g. `osm/bavaria-latest.osm.pbf`.
    pub name: String,
    pub sha256: Option<String>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Entry {
    url: String,
    etag: Option<String>,
    last_modified: Option<String>,
    size: u64,
    sha256: String,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Manifest {
    files: BTreeMap<String, Entry>,
}

/// The source does not exist: HTTP 404, or not in the mirror. Callers may treat it as "no such
/// tile" (elevation tiles over the sea do not exist).
#[derive(Debug)]
pub struct NotFound(pub String);

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotFound {}

/// How a fetch ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Read from the mirror.
    Mirror,
    /// The server said 304: the cached copy is current.
    NotModified,
    /// Downloaded (whole, or resumed from a partial download).
    Downloaded { resumed: bool },
}

pub struct Fetcher {
    pub cache: PathBuf,
    pub mirror: Option<PathBuf>,
    pub retries: u32,
    pub backoff: Duration,
    client: reqwest::blocking::Client,
}

impl Fetcher {
    pub fn new(cache: PathBuf, mirror: Option<PathBuf>, timeout: Duration) -> anyhow::Result<Fetcher> {
        // rustls with the ring provider (no aws-lc build; ring has no post-quantum key
        // exchange, hence the deprecation note); installing twice is harmless.
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
        let client = reqwest::blocking::Client::builder()
            .timeout(timeout)
            .connect_timeout(timeout)
            .user_agent(concat!("torpa/", env!("CARGO_PKG_VERSION")))
            .build()
            .context("building the HTTP client")?;
        Ok(Fetcher { cache, mirror, retries: 4, backoff: Duration::from_millis(500), client })
    }

    fn manifest_path(&self) -> PathBuf {
        self.cache.join("manifest.json")
    }

    fn manifest(&self) -> Manifest {
        std::fs::read_to_string(self.manifest_path())
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    }

    /// The SHA-256 of a cached download as the manifest recorded it, when the file on disk
    /// still has the recorded size (so a 4 GB extract is not hashed again on every run).
    pub fn cached_sha256(&self, name: &str, path: &Path) -> Option<String> {
        let entry = self.manifest().files.get(name).cloned()?;
        let on_disk = std::fs::metadata(path).ok()?.len();
        (path.starts_with(&self.cache) && on_disk == entry.size).then_some(entry.sha256)
    }

    fn save_manifest(&self, m: &Manifest) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(m)?;
        ddm::atomic::write(&self.manifest_path(), text.as_bytes()).context("writing the cache manifest")
    }

    /// Fetch `source`; returns the local path and how it was obtained.
    pub fn fetch(&self, source: &Source) -> anyhow::Result<(PathBuf, Outcome)> {
        if let Some(mirror) = &self.mirror {
            let path = mirror.join(&source.name);
            if path.is_dir() {
                bail!(
                    "{}: {} in the mirror is a directory: expected the file itself (a {} file)",
                    source.name,
                    path.display(),
                    path.extension().map_or("data".into(), |e| e.to_string_lossy().into_owned())
                );
            }
            if !path.is_file() {
                return Err(NotFound(format!(
                    "{}: not in the mirror {} (offline: expected {})",
                    source.name,
                    mirror.display(),
                    path.display()
                ))
                .into());
            }
            if let Some(expected) = &source.sha256 {
                let got = sha256_file(&path)?;
                if !got.eq_ignore_ascii_case(expected) {
                    bail!("{}: SHA-256 {got} does not match the expected {expected}", path.display());
                }
            }
            return Ok((path, Outcome::Mirror));
        }
        let mut attempt = 0;
        loop {
            match self.try_fetch(source) {
                Ok(r) => return Ok(r),
                Err(e) if attempt < self.retries && is_transient(&e) => {
                    attempt += 1;
                    let wait = self.backoff * 2u32.pow(attempt - 1);
                    tracing::warn!("{}: {e:#}; retry {attempt}/{} in {wait:?}", source.url, self.retries);
                    std::thread::sleep(wait);
                }
                Err(e) => return Err(e.context(format!("fetching {}", source.url))),
            }
        }
    }

    fn try_fetch(&self, source: &Source) -> anyhow::Result<(PathBuf, Outcome)> {
        let path = self.cache.join(&source.name);
        let part = part_path(&path);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut manifest = self.manifest();
        let known = manifest.files.get(&source.name).filter(|e| e.url == source.url && path.is_file()).cloned();
        let resume_from = std::fs::metadata(&part).map(|m| m.len()).unwrap_or(0);
        let mut request = self.client.get(&source.url);
        if resume_from > 0 {
            request = request.header(reqwest::header::RANGE, format!("bytes={resume_from}-"));
        } else if let Some(e) = &known {
            if let Some(tag) = &e.etag {
                request = request.header(reqwest::header::IF_NONE_MATCH, tag);
            }
            if let Some(lm) = &e.last_modified {
                request = request.header(reqwest::header::IF_MODIFIED_SINCE, lm);
            }
        }
        let mut response = request.send().map_err(|e| Transient(format!("request failed: {e}")))?;
        let status = response.status();
        if status == reqwest::StatusCode::NOT_MODIFIED {
            return Ok((path, Outcome::NotModified));
        }
        if status.is_server_error() {
            return Err(Transient(format!("server error {status}")).into());
        }
        if status == reqwest::StatusCode::NOT_FOUND {
            return Err(NotFound(format!("HTTP {status} for {} (expected 200 or 206)", source.url)).into());
        }
        if !status.is_success() {
            bail!("HTTP {status} for {} (expected 200 or 206)", source.url);
        }
        let resumed = status == reqwest::StatusCode::PARTIAL_CONTENT && resume_from > 0;
        let header = |h: reqwest::header::HeaderName| {
            response.headers().get(h).and_then(|v| v.to_str().ok()).map(str::to_string)
        };
        let etag = header(reqwest::header::ETAG);
        let last_modified = header(reqwest::header::LAST_MODIFIED);
        let announced = response.content_length();
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(resumed)
            .truncate(!resumed)
            .open(&part)
            .with_context(|| format!("opening {}", part.display()))?;
        let bar = crate::logging::progress_bar(announced.unwrap_or(0) + if resumed { resume_from } else { 0 });
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} {bar:30} {bytes}/{total_bytes} ({bytes_per_sec})")
                .expect("valid template"),
        );
        bar.set_message(source.name.clone());
        if resumed {
            bar.set_position(resume_from);
        }
        let mut received = 0u64;
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            let n = match response.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) => {
                    file.flush().ok();
                    return Err(Transient(format!("download interrupted after {received} bytes: {e}")).into());
                }
            };
            file.write_all(&buf[..n]).with_context(|| format!("writing {}", part.display()))?;
            received += n as u64;
            bar.inc(n as u64);
        }
        bar.finish_and_clear();
        file.sync_all().ok();
        drop(file);
        if let Some(expected) = announced
            && received < expected
        {
            return Err(Transient(format!("body truncated: {received} of {expected} bytes")).into());
        }
        let sha = sha256_file(&part)?;
        if let Some(expected) = &source.sha256
            && !sha.eq_ignore_ascii_case(expected)
        {
            let _ = std::fs::remove_file(&part);
            bail!("{}: SHA-256 {sha} does not match the expected {expected}; download discarded", source.url);
        }
        let size = std::fs::metadata(&part)?.len();
        std::fs::rename(&part, &path).with_context(|| format!("renaming into {}", path.display()))?;
        manifest
            .files
            .insert(source.name.clone(), Entry { url: source.url.clone(), etag, last_modified, size, sha256: sha });
        self.save_manifest(&manifest)?;
        Ok((path, Outcome::Downloaded { resumed }))
    }
}

/// A failure worth retrying.
#[derive(Debug)]
struct Transient(String);

impl std::fmt::Display for Transient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Transient {}

fn is_transient(e: &anyhow::Error) -> bool {
    e.downcast_ref::<Transient>().is_some()
}

fn part_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".part");
    path.with_file_name(name)
}

pub fn sha256_file(path: &Path) -> anyhow::Result<String> {
    let mut f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 256 * 1024];
    loop {
        let n = f.read(&mut buf).with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    //! Against a real HTTP/1.1 server on 127.0.0.1, started by the tests.

    use std::collections::HashMap;
    use std::io::{BufRead, BufReader, Write};
    use std::net::TcpListener;
    use std::sync::{Arc, Mutex};

    use super::*;

    fn body() -> Vec<u8> {
        (0..200_000u32).map(|i| (i % 251) as u8).collect()
    }

    struct Server {
        base: String,
        hits: Arc<Mutex<HashMap<String, usize>>>,
    }

    fn serve() -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let hits: Arc<Mutex<HashMap<String, usize>>> = Arc::default();
        let h = hits.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let Ok(mut stream) = stream else { continue };
                let mut reader = BufReader::new(stream.try_clone().unwrap());
                let mut line = String::new();
                if reader.read_line(&mut line).is_err() {
                    continue;
                }
                let path = line.split_whitespace().nth(1).unwrap_or("/").to_string();
                let mut headers = HashMap::new();
                loop {
                    let mut l = String::new();
                    if reader.read_line(&mut l).is_err() || l.trim().is_empty() {
                        break;
                    }
                    if let Some((k, v)) = l.split_once(':') {
                        headers.insert(k.trim().to_ascii_lowercase(), v.trim().to_string());
                    }
                }
                let n = {
                    let mut m = h.lock().unwrap();
                    let c = m.entry(path.clone()).or_insert(0);
                    *c += 1;
                    *c
                };
                let data = body();
                let range_from = headers
                    .get("range")
                    .and_then(|r| r.strip_prefix("bytes="))
                    .and_then(|r| r.trim_end_matches('-').parse::<usize>().ok());
                let mut respond = |status: &str, extra: &str, payload: &[u8], announce: usize| {
                    let head =
                        format!("HTTP/1.1 {status}\r\nContent-Length: {announce}\r\nConnection: close\r\n{extra}\r\n");
                    let _ = stream.write_all(head.as_bytes());
                    let _ = stream.write_all(payload);
                    let _ = stream.flush();
                };
                match path.as_str() {
                    "/data.bin" | "/cut.bin" => {
                        let etag = "ETag: \"v1\"\r\nLast-Modified: Sat, 12 Dec 2026 10:00:00 GMT\r\n";
                        if headers.get("if-none-match").map(String::as_str) == Some("\"v1\"") {
                            respond("304 Not Modified", etag, &[], 0);
                        } else if let Some(from) = range_from {
                            let cr = format!("{etag}Content-Range: bytes {from}-{}/{}\r\n", data.len() - 1, data.len());
                            respond("206 Partial Content", &cr, &data[from..], data.len() - from);
                        } else if path == "/cut.bin" && n == 1 {
                            // Announce everything, send 40 %, hang up.
                            respond("200 OK", etag, &data[..80_000], data.len());
                        } else {
                            respond("200 OK", etag, &data, data.len());
                        }
                    }
                    "/flaky.bin" if n <= 2 => respond("500 Internal Server Error", "", b"oops", 4),
                    "/flaky.bin" => respond("200 OK", "", &data, data.len()),
                    _ => respond("404 Not Found", "", b"no", 2),
                }
            }
        });
        Server { base, hits }
    }

    fn fetcher(dir: &Path) -> Fetcher {
        let mut f = Fetcher::new(dir.join("cache"), None, Duration::from_secs(5)).unwrap();
        f.backoff = Duration::from_millis(10);
        f
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("torpa-fetch-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn src(server: &Server, path: &str, sha256: Option<String>) -> Source {
        Source { url: format!("{}{path}", server.base), name: format!("x{path}"), sha256 }
    }

    fn sha_of(data: &[u8]) -> String {
        Sha256::digest(data).iter().map(|b| format!("{b:02x}")).collect()
    }

    #[test]
    fn downloads_then_revalidates_with_304() {
        let (s, d) = (serve(), tmp("304"));
        let f = fetcher(&d);
        let source = src(&s, "/data.bin", Some(sha_of(&body())));
        let (path, outcome) = f.fetch(&source).unwrap();
        assert_eq!(outcome, Outcome::Downloaded { resumed: false });
        assert_eq!(std::fs::read(&path).unwrap(), body());
        let (_, again) = f.fetch(&source).unwrap();
        assert_eq!(again, Outcome::NotModified);
        let manifest = std::fs::read_to_string(d.join("cache/manifest.json")).unwrap();
        assert!(manifest.contains(&sha_of(&body())) && manifest.contains(r#"\"v1\""#));
        assert_eq!(s.hits.lock().unwrap()["/data.bin"], 2);
        // The recorded SHA-256 is reused while the file keeps its size, never after.
        assert_eq!(f.cached_sha256(&source.name, &path), Some(sha_of(&body())));
        std::fs::write(&path, b"changed").unwrap();
        assert_eq!(f.cached_sha256(&source.name, &path), None);
    }

    #[test]
    fn a_404_fails_at_once_naming_the_status() {
        let (s, d) = (serve(), tmp("404"));
        let e = fetcher(&d).fetch(&src(&s, "/missing.bin", None)).unwrap_err();
        assert!(format!("{e:#}").contains("404"), "{e:#}");
        assert!(e.downcast_ref::<NotFound>().is_some(), "a 404 is a NotFound (a missing tile may be skipped)");
        assert_eq!(s.hits.lock().unwrap()["/missing.bin"], 1, "no retries for a 404");
        assert!(!d.join("cache/x/missing.bin").exists());
    }

    #[test]
    fn a_truncated_body_is_resumed_with_a_range_request() {
        let (s, d) = (serve(), tmp("cut"));
        let f = fetcher(&d);
        let (path, outcome) = f.fetch(&src(&s, "/cut.bin", Some(sha_of(&body())))).unwrap();
        assert_eq!(outcome, Outcome::Downloaded { resumed: true });
        assert_eq!(std::fs::read(&path).unwrap(), body());
        assert!(!part_path(&path).exists(), "no partial file left");
        assert_eq!(s.hits.lock().unwrap()["/cut.bin"], 2);
    }

    #[test]
    fn a_checksum_mismatch_discards_the_download() {
        let (s, d) = (serve(), tmp("sha"));
        let e = fetcher(&d).fetch(&src(&s, "/data.bin", Some("00".repeat(32)))).unwrap_err();
        assert!(format!("{e:#}").contains("does not match"), "{e:#}");
        let path = d.join("cache/x/data.bin");
        assert!(!path.exists() && !part_path(&path).exists(), "nothing under the final name, no part");
    }

    #[test]
    fn server_errors_are_retried_with_backoff() {
        let (s, d) = (serve(), tmp("500"));
        let (path, _) = fetcher(&d).fetch(&src(&s, "/flaky.bin", None)).unwrap();
        assert_eq!(std::fs::read(path).unwrap(), body());
        assert_eq!(s.hits.lock().unwrap()["/flaky.bin"], 3);
    }

    #[test]
    fn the_mirror_is_used_offline() {
        let d = tmp("mirror");
        let mirror = d.join("mirror");
        std::fs::create_dir_all(mirror.join("osm")).unwrap();
        std::fs::write(mirror.join("osm/a.pbf"), b"pbf").unwrap();
        let f = Fetcher::new(d.join("cache"), Some(mirror.clone()), Duration::from_secs(1)).unwrap();
        // An address nothing listens on: the network must not be needed.
        let source =
            Source { url: "http://127.0.0.1:9/a.pbf".into(), name: "osm/a.pbf".into(), sha256: Some(sha_of(b"pbf")) };
        let (path, outcome) = f.fetch(&source).unwrap();
        assert_eq!((path, outcome), (mirror.join("osm/a.pbf"), Outcome::Mirror));
        let missing = Source { name: "osm/b.pbf".into(), ..source };
        assert!(f.fetch(&missing).unwrap_err().to_string().contains("not in the mirror"));
        // A directory where the file should be is not "missing": it is the wrong thing.
        std::fs::create_dir_all(mirror.join("osm/c.pbf")).unwrap();
        let e = f.fetch(&Source { name: "osm/c.pbf".into(), ..missing }).unwrap_err();
        assert!(e.downcast_ref::<NotFound>().is_none(), "{e}");
        assert!(e.to_string().contains("is a directory: expected the file itself"), "{e}");
    }
}

//! The container image (`Dockerfile`). Every shared library the binaries link comes from a
//! package the runtime stage installs, or one those depend on, or the base's required set;
//! and the image is built for real — with no registry to pull from, its base made with
//! mmdebstrap from Debian's packages and imported into podman (runc, cgroupfs, no default
//! ulimits), the host's binaries copied in (`--target prebuilt`) — and run: `torpa validate`
//! and a heidelberg `tracks` + `batch` + `summarize` against the mounted sample data give
//! what the same commands give on the host.

use std::collections::{BTreeSet, VecDeque};
use std::path::Path;
use std::process::Command;

use crate::root;

fn stdout(cmd: &mut Command) -> Option<String> {
    let o = cmd.output().ok()?;
    o.status.success().then(|| String::from_utf8_lossy(&o.stdout).into_owned())
}

/// The packages the runtime stages' base (`runtime-base`) installs with apt-get.
fn runtime_packages(dockerfile: &str) -> Vec<String> {
    let runtime = dockerfile.split("\nFROM ").find(|s| s.contains("AS runtime-base")).expect("a runtime-base stage");
    let joined = runtime.replace("\\\n", " ");
    let install = joined.lines().find(|l| l.contains("apt-get install")).expect("the runtime stage installs packages");
    let after = install.split("apt-get install").nth(1).unwrap();
    after.split("&&").next().unwrap().split_whitespace().filter(|w| !w.starts_with('-')).map(String::from).collect()
}

/// The installed package that owns a file (usr-merged paths tried both ways).
fn owner(path: &str) -> Option<String> {
    let real = std::fs::canonicalize(path).ok()?.display().to_string();
    let mut candidates = vec![path.to_string(), real.clone()];
    for p in [path, real.as_str()] {
        match p.strip_prefix("/usr") {
            Some(rest) => candidates.push(rest.to_string()),
            None => candidates.push(format!("/usr{p}")),
        }
    }
    candidates.iter().find_map(|c| {
        let out = stdout(Command::new("dpkg-query").args(["-S", c]))?;
        Some(out.lines().next()?.split(':').next()?.trim().to_string())
    })
}

/// The installed packages `roots` depend on, themselves included (Depends and Pre-Depends,
/// every alternative that is installed).
fn closure(roots: &[String]) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut queue: VecDeque<String> = roots.iter().cloned().collect();
    while let Some(p) = queue.pop_front() {
        let Some(deps) = stdout(Command::new("dpkg-query").args(["-W", "-f", "${Depends}, ${Pre-Depends}", &p])) else {
            continue; // virtual or not installed
        };
        if !seen.insert(p) {
            continue;
        }
        for alt in deps.split([',', '|']) {
            let name = alt.split_whitespace().next().unwrap_or("").split(':').next().unwrap_or("");
            if !name.is_empty() && !seen.contains(name) {
                queue.push_back(name.to_string());
            }
        }
    }
    seen
}

#[test]
fn every_library_the_binary_links_comes_from_the_runtime_stage() {
    if stdout(Command::new("dpkg-query").arg("--version")).is_none() {
        println!("skipped: no dpkg here (not a Debian machine): the runtime packages cannot be checked");
        return;
    }
    let dockerfile = std::fs::read_to_string(root().join("Dockerfile")).unwrap();
    let packages = runtime_packages(&dockerfile);
    assert!(packages.contains(&"libgdal32".to_string()), "{packages:?}");
    assert!(dockerfile.contains("USER 10001") && dockerfile.contains("ENTRYPOINT [\"/usr/local/bin/torpa\"]"));
    let mut provided = closure(&packages);
    // The base image's own packages: Debian's required set (libc6, libgcc-s1, zlib1g, …).
    let required = stdout(Command::new("dpkg-query").args(["-W", "-f", "${Package} ${Priority}\n"])).unwrap();
    let base: Vec<String> = required
        .lines()
        .filter(|l| l.ends_with(" required"))
        .map(|l| l.split(' ').next().unwrap().to_string())
        .collect();
    provided.extend(closure(&base));
    // torpa-etl links GDAL and its dependencies; torpa none of them (it starts in
    // milliseconds and runs torpa-etl for `torpa tracks`).
    let ldd = stdout(Command::new("ldd").arg(env!("CARGO_BIN_EXE_torpa-etl"))).expect("ldd runs");
    let libs: Vec<&str> =
        ldd.lines().filter_map(|l| l.split("=> ").nth(1)).filter_map(|r| r.split(" (").next()).collect();
    assert!(libs.len() > 50, "{} libraries: torpa-etl links GDAL and its dependencies", libs.len());
    let plain = stdout(Command::new("ldd").arg(env!("CARGO_BIN_EXE_torpa"))).expect("ldd runs");
    assert!(!plain.contains("libgdal"), "torpa loads GDAL: {plain}");
    assert!(plain.lines().count() < 12, "torpa loads {} libraries: {plain}", plain.lines().count());
    let mut missing = Vec::new();
    for lib in libs {
        match owner(lib) {
            Some(pkg) if provided.contains(&pkg) => {}
            Some(pkg) => missing.push(format!("{lib} (from {pkg})")),
            None if Path::new(lib).exists() => missing.push(format!("{lib} (no package owns it)")),
            None => missing.push(format!("{lib} (not found)")),
        }
    }
    assert!(missing.is_empty(), "not installed by the runtime stage {packages:?}: {missing:#?}");
}

/// `cmd`'s output, or a failure naming it.
fn run(cmd: &mut Command) -> std::process::Output {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        o.status.success(),
        "{cmd:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Every file below `dir` whose path ends with one of `ends`, relative, with its bytes.
fn files(dir: &Path, ends: &[&str]) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().display().to_string();
            if rel.starts_with("runs") || rel.starts_with(".") || rel.contains("cache") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else if ends.iter().any(|x| rel.ends_with(x)) {
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn the_image_builds_from_debian_packages_and_runs_as_the_host_does() {
    for tool in ["podman", "mmdebstrap"] {
        if stdout(Command::new(tool).arg("--version")).is_none() {
            println!("skipped: {tool} is missing (make deps installs podman, runc and mmdebstrap)");
            return;
        }
    }
    if stdout(Command::new("id").arg("-u")).is_none_or(|u| u.trim() != "0") {
        println!("skipped: the image is built as root here (podman's rootful storage)");
        return;
    }
    let Some(data) = crate::tracks::sample_data() else { return };
    let dir = crate::out_dir("image");
    std::fs::create_dir_all(&dir).unwrap();
    // podman as this machine runs it: runc, cgroupfs, no default ulimits.
    let conf = dir.join("containers.conf");
    std::fs::write(
        &conf,
        "[containers]\ndefault_ulimits = []\n[engine]\ncgroup_manager = \"cgroupfs\"\nruntime = \"runc\"\nevents_logger = \"file\"\n",
    )
    .unwrap();
    let podman = || {
        let mut c = Command::new("podman");
        c.env("CONTAINERS_CONF", &conf);
        c
    };
    // The base: Debian bookworm from its packages (the machine's mirror), imported.
    let base = dir.join("base.tar");
    run(Command::new("mmdebstrap").args(["--quiet", "--variant=apt", "bookworm"]).arg(&base));
    let tag = format!("localhost/torpa-test-base:{}", std::process::id());
    run(podman().args(["import", "--quiet"]).arg(&base).arg(&tag));
    // The context: the Dockerfile, the region configs and the binaries this test runs.
    let ctx = dir.join("context");
    std::fs::create_dir_all(ctx.join("target/release")).unwrap();
    std::fs::create_dir_all(ctx.join("config")).unwrap();
    std::fs::copy(root().join("Dockerfile"), ctx.join("Dockerfile")).unwrap();
    run(Command::new("cp").arg("-r").arg(root().join("config/regions")).arg(ctx.join("config/")));
    for (bin, path) in [("torpa", env!("CARGO_BIN_EXE_torpa")), ("torpa-etl", env!("CARGO_BIN_EXE_torpa-etl"))] {
        std::fs::copy(path, ctx.join("target/release").join(bin)).unwrap();
    }
    let image = format!("localhost/torpa-test:{}", std::process::id());
    run(podman()
        .args(["build", "--quiet", "--network", "host", "--target", "prebuilt", "--build-arg"])
        .arg(format!("RUNTIME_IMAGE={tag}"))
        .args(["-t", &image])
        .arg(&ctx));
    // torpa validate: the same report inside as on the host.
    let inside = run(podman().args(["run", "--rm", "--network", "none", &image, "validate"]));
    let host = crate::torpa(&["validate"]);
    assert_eq!(String::from_utf8_lossy(&inside.stdout), String::from_utf8_lossy(&host.stdout));
    // A heidelberg night inside, the sample data mounted read-only, the results on the host.
    let data_in = dir.join("in-container");
    std::fs::create_dir_all(&data_in).unwrap();
    run(Command::new("chown").arg("10001").arg(&data_in));
    let flags = ["--population", "16", "--generations", "2"];
    let inside = |args: &[&str]| {
        run(podman()
            .args(["run", "--rm", "--network", "none", "-v"])
            .arg(format!("{}:/mirror:ro", data.display()))
            .arg("-v")
            .arg(format!("{}:/data", data_in.display()))
            .arg(&image)
            .args(args))
    };
    inside(&[
        "tracks",
        "--region",
        "/etc/torpa/regions/heidelberg.toml",
        "--mirror",
        "/mirror",
        "--cache",
        "/data/cache",
        "--out",
        "/data/tracks",
    ]);
    let mut batch = vec!["batch", "--tracks", "/data/tracks", "--out", "/data/results"];
    batch.extend(flags);
    inside(&batch);
    inside(&["summarize", "--tracks", "/data/tracks", "--results", "/data/results", "--out", "/data/summary"]);
    // The same on the host.
    let on_host = dir.join("on-host");
    let (t, r, s) = (on_host.join("tracks"), on_host.join("results"), on_host.join("summary"));
    let o = crate::tracks::tracks(&root().join("config/regions/heidelberg.toml"), &data, &t);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut batch = vec!["batch", "--tracks", t.to_str().unwrap(), "--out", r.to_str().unwrap()];
    batch.extend(flags);
    assert!(crate::torpa(&batch).status.success());
    assert!(crate::summarize(&t, &r, &s).status.success());
    let ends = [".xml", ".parquet", ".geojson", "report.md", "summary.md", ".svg"];
    let (a, b) = (files(&data_in, &ends), files(&on_host, &ends));
    assert!(a.len() > 40, "{} files from the container", a.len());
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{p} differs between the container and the host");
    }
    let _ = podman().args(["rmi", "-f", &image, &tag]).output();
    std::fs::remove_dir_all(dir).unwrap();
}

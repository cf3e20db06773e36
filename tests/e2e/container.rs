//! The container image (`Dockerfile`): it cannot be built here (no registry), so what can go
//! wrong in it is checked against this machine's packages: every shared library the binary
//! links comes from a package that the runtime stage installs, or from one those depend on,
//! or from the base image's required packages.

use std::collections::{BTreeSet, VecDeque};
use std::path::Path;
use std::process::Command;

use crate::root;

fn stdout(cmd: &mut Command) -> Option<String> {
    let o = cmd.output().ok()?;
    o.status.success().then(|| String::from_utf8_lossy(&o.stdout).into_owned())
}

/// The packages the last `FROM` stage installs with apt-get.
fn runtime_packages(dockerfile: &str) -> Vec<String> {
    let runtime = dockerfile.rsplit("\nFROM ").next().unwrap();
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

//! The nightly on a real Slurm cluster (issue 22, item 1): a single-node cluster this test
//! starts from Debian's packages (`deploy/slurm-local.sh`: munged, slurmctld, slurmd with
//! proctrack/linuxproc, task/none, select/cons_tres; config, state and logs in a temporary
//! folder, ports on 127.0.0.1, stopped by their pids at the end). `make nightly ENGINE=slurm`
//! runs tracks → an array of shards → the network's columns → the network → the summary as
//! chained jobs; one shard's torpa is killed (-9) mid-run and runs again within its job; the
//! tables equal a local `make nightly`'s byte for byte; exit 3 of a step still reaches the end
//! and the night says 3; a step that fails stops the chain and the night says which.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::{out_dir, root};

/// The cluster, stopped when dropped (a failing test too).
struct Cluster {
    dir: PathBuf,
    conf: String,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash").arg(root().join("deploy/slurm-local.sh")).arg("stop").arg(&self.dir).status();
    }
}

fn start(dir: &Path) -> Option<Cluster> {
    let uid = Command::new("id").arg("-u").output().ok()?;
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        println!("skipped: the single-node Slurm cluster runs its daemons as root");
        return None;
    }
    for tool in ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol"] {
        if Command::new("sh").args(["-c", &format!("command -v {tool}")]).output().ok()?.stdout.is_empty() {
            println!("skipped: {tool} is missing (make deps installs munge, slurmctld, slurmd and slurm-client)");
            return None;
        }
    }
    let o = Command::new("bash").arg(root().join("deploy/slurm-local.sh")).arg("start").arg(dir).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "slurm-local.sh start: {text}{}", String::from_utf8_lossy(&o.stderr));
    let conf = text.trim().strip_prefix("export SLURM_CONF=").expect("the config's path").to_string();
    Some(Cluster { dir: dir.to_path_buf(), conf })
}

fn nightly(cluster: Option<&Cluster>, region: &str, out: &Path, torpa: &str, flags: &str, data: &Path) -> Command {
    let mut c = Command::new("make");
    c.args(["-s", "nightly", &format!("REGION={region}"), "SHARDS=3"])
        .arg(format!("NIGHTLY_OUT={}", out.display()))
        .arg(format!("OPTIMIZE_FLAGS={flags}"))
        .arg(format!("TORPA_BIN={torpa}"))
        .env("TORPA_SAMPLE_DATA", data)
        .current_dir(root());
    if let Some(k) = cluster {
        c.arg("ENGINE=slurm").env("SLURM_CONF", &k.conf);
    }
    c
}

#[test]
fn the_nightly_runs_on_a_real_slurm_cluster_survives_a_killed_shard_and_equals_the_local_one() {
    let Some(data) = crate::tracks::sample_data() else { return };
    let dir = out_dir("slurm");
    let Some(cluster) = start(&dir.join("cluster")) else { return };
    let torpa = env!("CARGO_BIN_EXE_torpa");
    let flags = "--population 24 --generations 8";
    let on_slurm = dir.join("slurm");
    let mut child = nightly(Some(&cluster), "heidelberg", &on_slurm, torpa, flags, &data)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Kill one shard's torpa while it optimises: it runs again within its job and resumes.
    let pattern = format!("batch --tracks {}/tracks/heidelberg", on_slurm.display());
    let started = Instant::now();
    let mut killed = None;
    while started.elapsed() < Duration::from_secs(600) && killed.is_none() {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        let o = Command::new("pgrep").args(["-f", &pattern]).output().unwrap();
        if let Some(pid) = String::from_utf8_lossy(&o.stdout).split_whitespace().next().map(str::to_string) {
            std::thread::sleep(Duration::from_millis(400));
            if Command::new("kill").args(["-9", &pid]).status().unwrap().success() {
                killed = Some(pid);
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    let log = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    println!("{log}");
    assert_eq!(o.status.code(), Some(0), "make nightly ENGINE=slurm: {log}");
    assert!(killed.is_some(), "no shard was seen running to kill");
    let logs: String = std::fs::read_dir(on_slurm.join("logs"))
        .unwrap()
        .filter_map(|e| std::fs::read_to_string(e.unwrap().path()).ok())
        .collect();
    assert!(logs.contains("torpa died of signal 9: running it again"), "the killed shard did not run again: {logs}");
    assert!(on_slurm.join("summary/heidelberg/summary.md").exists());
    // The same night on this machine: the same tables, byte for byte.
    let local = dir.join("local");
    let o = nightly(None, "heidelberg", &local, torpa, flags, &data).output().unwrap();
    assert!(o.status.success(), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let (a, b) = (crate::nightly::tables(&on_slurm.join("results")), crate::nightly::tables(&local.join("results")));
    assert!(a.len() >= 3 * 10, "{} files", a.len());
    assert_eq!(a.iter().map(|(p, _)| p).collect::<Vec<_>>(), b.iter().map(|(p, _)| p).collect::<Vec<_>>());
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{p} differs between the Slurm night and the local one");
    }
    // Exit 3 (data failures, recorded) keeps its meaning: a step that ends with it lets the
    // chain go on, and the night ends with 3. A torpa whose batch shards say 3 after their work:
    let (code, log, partial) = night_with(
        &cluster,
        &dir,
        &data,
        "partial",
        &format!("\"{torpa}\" \"$@\"; rc=$?\ncase \" $* \" in *\" batch \"*) [ $rc = 0 ] && exit 3;; esac\nexit $rc"),
    );
    assert_eq!(code, Some(3), "{log}");
    assert!(log.contains("some steps recorded data failures"), "{log}");
    assert!(
        partial.join("results/network/summary.md").exists() && partial.join("summary/lauf/summary.md").exists(),
        "{log}"
    );
    // A step that fails outright stops the chain: its dependants are cancelled, and the
    // night ends with 1 naming the job.
    let (code, log, failed) = night_with(
        &cluster,
        &dir,
        &data,
        "failed",
        &format!("case \" $* \" in *\" batch \"*) exit 1;; esac\nexec \"{torpa}\" \"$@\""),
    );
    assert_eq!(code, Some(1), "{log}");
    assert!(log.contains("torpa-optimise"), "{log}");
    assert!(!failed.join("results/network").exists() && !failed.join("summary").exists(), "{log}");
    drop(cluster);
    std::fs::remove_dir_all(dir).unwrap();
}

/// The lauf night as an operator runs it (`deploy/nightly-slurm.sh`, 2 shards, WAIT=1; make's
/// own exit would be 2 for any failed recipe), with torpa behind the shell `wrapper`, in
/// `dir/name`: the script's exit code, its output, and its data folder.
fn night_with(cluster: &Cluster, dir: &Path, data: &Path, name: &str, wrapper: &str) -> (Option<i32>, String, PathBuf) {
    let torpa = dir.join(format!("torpa-{name}"));
    std::fs::write(&torpa, format!("#!/bin/sh\n{wrapper}\n")).unwrap();
    Command::new("chmod").arg("755").arg(&torpa).status().unwrap();
    let out = dir.join(name);
    std::fs::create_dir_all(&out).unwrap();
    let o = Command::new("bash")
        .arg(root().join("deploy/nightly-slurm.sh"))
        .env("SLURM_CONF", &cluster.conf)
        .envs([("REGION", "lauf"), ("SHARDS", "2"), ("WAIT", "1"), ("FLAGS", "--population 16 --generations 2")])
        .env("DATA", &out)
        .env("REGIONS", root().join("config/regions"))
        .env("TORPA", &torpa)
        .env("MIRROR", data)
        .current_dir(&out)
        .output()
        .unwrap();
    (o.status.code(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)), out)
}

//! The cluster manifests (`deploy/`), validated against Kubernetes' published schemas with
//! kubernetes-validate (pinned in tests/readers/requirements.txt, installed by `make pyenv`),
//! not by eye; and the exit code the Job's podFailurePolicy acts on is the one torpa gives.

use std::path::PathBuf;

use crate::root;

#[test]
fn the_cluster_manifests_validate_against_the_kubernetes_schemas() {
    let Some(python) = std::env::var_os("TORPA_PYTHON").map(PathBuf::from) else {
        println!("skipped: TORPA_PYTHON is not set (make test sets up target/py with kubernetes-validate)");
        return;
    };
    let validate = python.with_file_name("kubernetes-validate");
    let manifest = root().join("deploy/torpa-batch.yaml");
    // --strict: unknown fields are errors too (a misspelt field is otherwise silently ignored).
    let o = std::process::Command::new(&validate)
        .args(["--strict", "-k", "1.33.0"])
        .arg(&manifest)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", validate.display()));
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    println!("{text}");
    assert!(o.status.success(), "{text}");
    assert!(!text.contains("ERROR") && text.matches(" passed for resource ").count() == 2, "{text}");
    // The index fails without a retry on torpa's "some tracks failed for data reasons".
    let yaml = std::fs::read_to_string(&manifest).unwrap();
    assert!(yaml.contains("action: FailIndex") && yaml.contains("values: [3]"), "{yaml}");
}

/// Runs deploy/nightly-slurm.sh against a fake `sbatch` that records each submission and
/// answers job ids 101, 102, …
fn slurm_submissions(dir: &std::path::Path) -> Vec<Vec<String>> {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let log = dir.join("sbatch.log");
    let sbatch = bin.join("sbatch");
    std::fs::write(
        &sbatch,
        format!(
            "#!/bin/sh\nn=$(( $(cat {0}.n 2>/dev/null || echo 100) + 1 ))\necho $n > {0}.n\nfor a in \"$@\"; do printf '%s\\0' \"$a\"; done >> {0}\nprintf '\\n' >> {0}\necho $n\n",
            log.display()
        ),
    )
    .unwrap();
    std::process::Command::new("chmod").arg("755").arg(&sbatch).status().unwrap();
    let o = std::process::Command::new("bash")
        .arg(root().join("deploy/nightly-slurm.sh"))
        .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
        .env("SHARDS", "16")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains(
            "tracks 101, optimise 102 (array of 16), network columns 103 (array of 16), network 104, summary 105"
        ),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let text = std::fs::read(&log).unwrap();
    text.split(|b| *b == b'\n')
        .filter(|l| !l.is_empty())
        .map(|l| {
            l.split(|b| *b == 0).filter(|a| !a.is_empty()).map(|a| String::from_utf8_lossy(a).into_owned()).collect()
        })
        .collect()
}

#[test]
fn the_slurm_chain_submits_five_dependent_jobs_and_goes_on_only_at_exit_3() {
    let dir = crate::out_dir("slurm");
    let jobs = slurm_submissions(&dir);
    assert_eq!(jobs.len(), 5, "{jobs:?}");
    let has = |job: &[String], arg: &str| job.iter().any(|a| a == arg);
    assert!(!jobs[0].iter().any(|a| a.starts_with("--dependency")));
    assert!(has(&jobs[1], "--dependency=afterok:101") && has(&jobs[1], "--array=0-15"), "{:?}", jobs[1]);
    assert!(has(&jobs[2], "--dependency=afterok:102") && has(&jobs[2], "--array=0-15"), "{:?}", jobs[2]);
    assert!(has(&jobs[3], "--dependency=afterok:103"), "{:?}", jobs[3]);
    assert!(has(&jobs[4], "--dependency=afterok:104"), "{:?}", jobs[4]);
    let wrap = |job: &[String]| job[job.iter().position(|a| a == "--wrap").unwrap() + 1].clone();
    assert!(wrap(&jobs[0]).contains("tracks --region /etc/torpa/regions/germany.toml"));
    assert!(wrap(&jobs[1]).contains("batch --tracks /data/tracks/germany --out /data/results --shards 16"));
    assert!(wrap(&jobs[2]).contains("network --tracks /data/tracks/germany --out /data/results --shards 16"));
    assert!(wrap(&jobs[3]).contains("network --tracks /data/tracks/germany --out /data/results"));
    assert!(!wrap(&jobs[3]).contains("--shard"));
    assert!(wrap(&jobs[4]).contains("summarize"));
    // Each wrapped command, run with a fake torpa: exit 3 lets the chain go on, 1 stops it.
    for (torpa_rc, job_rc) in [(0, 0), (3, 0), (1, 1), (101, 101)] {
        let fake = dir.join(format!("torpa-{torpa_rc}"));
        std::fs::write(&fake, format!("#!/bin/sh\nexit {torpa_rc}\n")).unwrap();
        std::process::Command::new("chmod").arg("755").arg(&fake).status().unwrap();
        let cmd = wrap(&jobs[1]).replacen("torpa", fake.to_str().unwrap(), 1);
        let rc = std::process::Command::new("sh").args(["-c", &cmd]).status().unwrap().code();
        assert_eq!(rc, Some(job_rc), "torpa exit {torpa_rc}: {cmd}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_argo_nightly_validates_against_argos_schema_and_chains_its_steps() {
    let Some(python) = std::env::var_os("TORPA_PYTHON").map(PathBuf::from) else {
        println!("skipped: TORPA_PYTHON is not set (make test sets up target/py with hera)");
        return;
    };
    let manifest = root().join("deploy/torpa-nightly.argo.yaml");
    let o = std::process::Command::new(&python)
        .arg(root().join("tests/readers/validate_argo.py"))
        .arg(&manifest)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    let yaml = std::fs::read_to_string(&manifest).unwrap();
    for needed in [
        "depends: tracks",
        "depends: optimise",
        "depends: network-columns",
        "depends: network",
        "withSequence:",
        "--shard {{item}}/{{workflow.parameters.shards}}",
        "[ $rc = 3 ] && exit 0",
        "activeDeadlineSeconds:",
        "timezone: Europe/Berlin",
        "claimName: torpa-data",
    ] {
        assert!(yaml.contains(needed), "the nightly lacks {needed:?}");
    }
    // The region configs the tracks step reads are in the image.
    let dockerfile = std::fs::read_to_string(root().join("Dockerfile")).unwrap();
    assert!(dockerfile.contains("COPY config/regions /etc/torpa/regions"));
}

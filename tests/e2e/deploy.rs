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

//! The README's fresh-machine commands: `make deps` runs apt-get directly as root and
//! through sudo as a user, whether or not sudo is installed (a bare Debian has none).

use std::path::Path;
use std::process::Command;

use crate::{out_dir, root};

/// `make -n deps` on a PATH that holds only make and a shell, a fake `id` reporting `uid`,
/// and a fake `sudo` if `sudo`: the recipe it would run, with gdal-config and xmllint absent.
fn deps_recipe(dir: &Path, uid: u32, sudo: bool) -> String {
    let bin = dir.join(format!("bin-{uid}-{sudo}"));
    std::fs::create_dir_all(&bin).unwrap();
    for tool in ["make", "bash", "sh"] {
        let real = ["/usr/bin", "/bin"].iter().map(|d| Path::new(d).join(tool)).find(|p| p.exists()).unwrap();
        let _ = std::os::unix::fs::symlink(real, bin.join(tool));
    }
    let script = |name: &str, body: &str| {
        let p = bin.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
        Command::new("/bin/chmod").arg("755").arg(&p).status().unwrap();
    };
    script("id", &format!("echo {uid}"));
    if sudo {
        script("sudo", "exec \"$@\"");
    }
    let o = Command::new(bin.join("make"))
        .args(["-n", "-s", "deps", "CARGO=make"])
        .env_clear()
        .env("PATH", &bin)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn make_deps_uses_sudo_only_for_a_user_who_has_it() {
    let dir = out_dir("setup");
    for (uid, sudo, expect_sudo) in [(0, false, false), (0, true, false), (1000, true, true), (1000, false, false)] {
        let recipe = deps_recipe(&dir, uid, sudo);
        assert!(recipe.contains("apt-get install"), "uid {uid}: gdal-config is absent, so it installs: {recipe}");
        assert_eq!(
            recipe.contains("sudo apt-get"),
            expect_sudo,
            "uid {uid}, sudo {}: {recipe}",
            if sudo { "installed" } else { "absent" }
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

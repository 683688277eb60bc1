//! Helpers that the tests of the `geardyn` command share.

// Each test target uses some of them.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's root: the examples' paths are relative to it.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The `geardyn` binary with `args`, to be run in the repository's root.
pub fn command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_geardyn"));
    c.args(args).current_dir(root());
    c
}

/// Runs the `geardyn` binary with `args` in the repository's root.
pub fn geardyn(args: &[&str]) -> Output {
    command(args).output().expect("the geardyn binary runs")
}

/// A fresh, empty folder for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A fresh folder with the paper's simulation 1 as `sim1.toml` and `text` as
/// `file` (a design or sweep whose base is `sim1.toml`): the folder and the file.
pub fn with_sim1(name: &str, file: &str, text: &str) -> (PathBuf, PathBuf) {
    let dir = tmp(name);
    std::fs::copy(
        root().join("examples/paper/sim1.toml"),
        dir.join("sim1.toml"),
    )
    .unwrap();
    std::fs::write(dir.join(file), text).unwrap();
    (dir.clone(), dir.join(file))
}

/// The one JSON object a successful run printed.
pub fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

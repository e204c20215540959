//! What the command-line test files share: the binary, a scratch folder per
//! test process, and the small scenario of a quick table.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The `railgreen` binary under test.
pub fn railgreen() -> Command {
    Command::new(env!("CARGO_BIN_EXE_railgreen"))
}

/// `name` in this test process's scratch folder `railgreen-<tag>-<pid>`.
pub fn scratch(tag: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("railgreen-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create the scratch folder");
    dir.join(name)
}

/// The flags of the small scenario (N = 2 at 0 and 1.8 m, 2 phases, 2 ms
/// memory) after the speed, up to `--out`.
pub const TINY_SCENARIO: [&str; 12] = [
    "--loads",
    "0,1.8",
    "--samples-per-period",
    "16",
    "--phases",
    "2",
    "--memory",
    "0.002",
    "--points-per-bay",
    "8",
    "--quiet",
    "--out",
];

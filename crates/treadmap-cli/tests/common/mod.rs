//! Helpers for tests that run the real `treadmap` binary.
#![allow(dead_code)]

use assert_cmd::Command;
use std::path::Path;

pub struct Output {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

pub fn treadmap(args: &[&str], dir: &Path) -> Output {
    treadmap_with_env(args, dir, &[])
}

/// [`treadmap`] with these environment variables set.
pub fn treadmap_with_env(args: &[&str], dir: &Path, env: &[(&str, &str)]) -> Output {
    let out = Command::cargo_bin("treadmap")
        .expect("binary builds")
        .args(args)
        .envs(env.iter().copied())
        .current_dir(dir)
        .output()
        .expect("binary runs");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The standard output of one run of `args` per entry of `threads` (each its
/// `RAYON_NUM_THREADS`), every run asserted to succeed.
pub fn stdout_on_threads(args: &[&str], dir: &Path, threads: &[&str]) -> Vec<String> {
    threads
        .iter()
        .map(|n| {
            let out = treadmap_with_env(args, dir, &[("RAYON_NUM_THREADS", n)]);
            assert_eq!(out.code, 0, "{}", out.stderr);
            out.stdout
        })
        .collect()
}

/// Asserts the command failed the way bad input must fail: exit 1, one `error: FILE: …` line
/// containing `needle`, no panic.
pub fn assert_clean_failure(out: &Output, file: &str, needle: &str) {
    assert_eq!(out.code, 1, "exit code; stderr: {}", out.stderr);
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one error line, got: {:?}", out.stderr);
    let prefix = format!("error: {file}: ");
    assert!(
        lines[0].starts_with(&prefix),
        "`{}` should start with `{prefix}`",
        lines[0]
    );
    assert!(
        lines[0].contains(needle),
        "`{}` should mention `{needle}`",
        lines[0]
    );
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
}

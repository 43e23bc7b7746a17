//! `ADACRED_KERNEL_LEVEL` (read once per process) in child processes of this test binary: a
//! valid level is used; an unknown or unavailable one falls back to the best level with a
//! message on stderr, never a panic.

use adacred_kernels::{LEVEL_ENV, Level, best_level, env_level, level};
use std::process::Command;

/// Marks the child process.
const CHILD: &str = "ADACRED_KERNELS_TEST_CHILD";

/// In a child: prints the level in use and what `env_level` says (a no-op otherwise).
#[test]
fn child_report() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    println!("LEVEL={} ENV_OK={}", level(), env_level().is_ok());
}

/// stdout + stderr of `child_report` run with `ADACRED_KERNEL_LEVEL=value`.
fn run_child(value: &str) -> String {
    let out = Command::new(std::env::current_exe().unwrap())
        .args(["child_report", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .env(LEVEL_ENV, value)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child with {value:?} failed: {text}");
    text
}

#[test]
fn the_environment_forces_a_level_and_a_bad_value_falls_back_to_the_best_with_a_message() {
    for l in Level::ALL {
        let text = run_child(l.name());
        if l.is_available() {
            assert!(text.contains(&format!("LEVEL={l} ENV_OK=true")), "{text}");
        } else {
            eprintln!("note: kernel level {l} is not available on this CPU: checking the fallback");
            assert!(
                text.contains(&format!("LEVEL={} ENV_OK=false", best_level())),
                "{text}"
            );
            assert!(text.contains("not available on this CPU"), "{text}");
        }
    }
    let text = run_child("sse9");
    assert!(
        text.contains(&format!("LEVEL={} ENV_OK=false", best_level())),
        "{text}"
    );
    assert!(text.contains("unknown kernel level \"sse9\""), "{text}");
    // empty means unset
    assert!(run_child("").contains(&format!("LEVEL={} ENV_OK=true", best_level())));
}

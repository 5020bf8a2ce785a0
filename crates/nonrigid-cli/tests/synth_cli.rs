//! `nonrigid synth` end to end: a tiny benchmark is written in the SHREC layout, and bad
//! arguments exit with code 2.

use std::process::Command;

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("nonrigid-synth-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn synth_writes_the_shrec_layout() {
    let out = scratch("ok");
    let status = Command::new(env!("CARGO_BIN_EXE_nonrigid"))
        .args([
            "synth",
            "--classes",
            "1",
            "--per-class",
            "2",
            "--topology-changed",
            "1",
        ])
        .args(["--vertices", "3000", "--seed", "3", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    assert!(status.stdout.is_empty(), "--quiet prints nothing");
    for f in ["T0.off", "T1.off", "test.cla", "meta.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let cla = std::fs::read_to_string(out.join("test.cla")).unwrap();
    assert!(cla.starts_with("PSB 1\n1 2\n"), "{cla}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_arguments_exit_with_code_two() {
    let out = scratch("bad");
    let r = Command::new(env!("CARGO_BIN_EXE_nonrigid"))
        .args(["synth", "--classes", "0", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("classes"));
    let _ = std::fs::remove_dir_all(&out);
}

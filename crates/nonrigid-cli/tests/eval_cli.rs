//! `nonrigid eval` end to end: the table, the files, and exit code 2 on bad input.

use std::path::Path;
use std::process::Command;

/// A fresh folder under the target's temp dir (the CLI crate has no tempfile dependency),
/// removed when dropped.
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        let p = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("eval_cli-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn nonrigid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nonrigid"))
}

/// Six models in two classes (ids out of order in the .cla) and two runs: a perfect one, in
/// SHREC text, and a reversed one, in PSB binary.
fn setup(dir: &Path) {
    std::fs::write(
        dir.join("test.cla"),
        "PSB 1\n2 6\n\nA 0 3\n0\n4\n2\n\nB 0 3\n1\n3\n5\n",
    )
    .unwrap();
    let class = |i: usize| [0, 1, 0, 1, 0, 1][i];
    let mut text = String::new();
    let mut bin = Vec::new();
    for i in 0..6 {
        let row: Vec<String> = (0..6)
            .map(|j| ((class(i) != class(j)) as u8).to_string())
            .collect();
        text.push_str(&row.join(" "));
        text.push('\n');
        for j in 0..6 {
            bin.extend(((class(i) == class(j)) as u8 as f32).to_le_bytes());
        }
    }
    std::fs::write(dir.join("good.txt"), text).unwrap();
    std::fs::write(dir.join("bad.matrix"), bin).unwrap();
}

#[test]
fn prints_the_table_and_writes_the_files() {
    let dir = Scratch::new("ok");
    setup(dir.path());
    let out = dir.path().join("res");
    let o = nonrigid()
        .current_dir(dir.path())
        .args([
            "eval",
            "--cla",
            "test.cla",
            "good.txt",
            "bad.matrix",
            "--per-class",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        lines[0].contains("NN") && lines[0].contains("E max"),
        "{stdout}"
    );
    // Perfect: NN = FT = ST = DCG = 1; m = 2, K = 5: E = 4/7 = its ceiling.
    assert!(lines[1].starts_with("good"));
    assert_eq!(lines[1].matches("1.0000").count(), 4, "{}", lines[1]);
    assert_eq!(lines[1].matches("0.5714").count(), 2, "{}", lines[1]);
    assert!(lines[2].starts_with("bad") && lines[2].contains("0.0000"));
    assert!(stdout.contains("per class"));
    for f in [
        "table.md",
        "table.csv",
        "results.json",
        "pr.svg",
        "pr.png",
        "measures.svg",
        "measures.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let good = &json["runs"][0];
    assert_eq!(good["name"], "good");
    // Row k is the model with the k-th smallest id: row 1 is model "1", of class B.
    assert_eq!(good["per_model"][1]["name"], "1");
    assert_eq!(good["per_model"][1]["class"], 1);
    // --names and --macro.
    let o = nonrigid()
        .current_dir(dir.path())
        .args([
            "eval", "--cla", "test.cla", "good.txt", "--names", "Perfect", "--macro", "--out", "m",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("Perfect"));
}

fn bad(args: &[&str], dir: &Path, want: &str) {
    let o = nonrigid().current_dir(dir).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: {err}");
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let dir = Scratch::new("bad");
    let d = dir.path();
    setup(d);
    std::fs::write(d.join("small.txt"), "0 1\n1 0\n").unwrap();
    bad(
        &["eval", "--cla", "test.cla", "small.txt"],
        d,
        "2 x 2, but the classification has 6",
    );
    let mut nan = std::fs::read_to_string(d.join("good.txt")).unwrap();
    nan = nan.replacen('1', "nan", 1);
    std::fs::write(d.join("nan.txt"), nan).unwrap();
    bad(
        &["eval", "--cla", "test.cla", "nan.txt"],
        d,
        "row 0, column 1",
    );
    std::fs::write(
        d.join("dup.cla"),
        "PSB 1\n2 6\nA 0 3\n0\n4\n2\nB 0 3\n1\n3\n0\n",
    )
    .unwrap();
    bad(
        &["eval", "--cla", "dup.cla", "good.txt"],
        d,
        "dup.cla:10: model '0' listed twice",
    );
    std::fs::write(
        d.join("count.cla"),
        "PSB 1\n2 7\nA 0 3\n0\n4\n2\nB 0 3\n1\n3\n5\n",
    )
    .unwrap();
    bad(&["eval", "--cla", "count.cla", "good.txt"], d, "7 models");
    std::fs::write(
        d.join("stray.cla"),
        "PSB 1\n2 6\nA 0 3\n0\n4\n2\nB 0 3\n1\n3\n5\n9\n",
    )
    .unwrap();
    bad(&["eval", "--cla", "stray.cla", "good.txt"], d, "stray");
    bad(
        &["eval", "--cla", "test.cla", "missing.txt"],
        d,
        "missing.txt",
    );
    bad(
        &["eval", "--cla", "test.cla", "good.txt", "--names", "a,b"],
        d,
        "2 names for 1 runs",
    );
}

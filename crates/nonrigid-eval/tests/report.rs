//! Tables, results.json and charts written for a set of runs.

use nonrigid_eval::report::{csv_table, markdown_table, per_class_table, text_table};
use nonrigid_eval::{evaluate, write_outputs, Averaging, DistMatrix, Evaluation};

fn runs() -> Vec<(String, Evaluation)> {
    let class_of: Vec<usize> = (0..30).map(|i| i % 3).collect();
    let names: Vec<String> = ["a", "b", "misc"].iter().map(|s| s.to_string()).collect();
    let perfect = DistMatrix::from_fn(30, |i, j| (class_of[i] != class_of[j]) as u8 as f64);
    let noisy = DistMatrix::from_fn(30, |i, j| ((i * 7 + j * 13) % 11) as f64);
    vec![
        ("perfect".into(), evaluate(&perfect, &class_of, &names)),
        ("noisy, run".into(), evaluate(&noisy, &class_of, &names)),
    ]
}

#[test]
fn tables_show_four_decimals_and_the_e_ceiling() {
    let r = runs();
    let t = text_table(&r, Averaging::Micro);
    let first = t.lines().nth(1).unwrap();
    // Perfect run with |C| = 10, N = 30: K = 29, E max = 2(9/29)/(1 + 9/29) = 18/38.
    assert!(first.starts_with("perfect"));
    assert!(
        first.contains("1.0000") && first.contains("0.4737"),
        "{first}"
    );
    assert_eq!(t.lines().count(), 3);
    let md = markdown_table(&r, Averaging::Macro);
    assert!(md.starts_with("| Run | NN | FT | ST | E | DCG | E max |"));
    let csv = csv_table(&r, Averaging::Micro);
    assert!(csv.lines().nth(2).unwrap().starts_with("\"noisy, run\","));
    let pc = per_class_table(&r[0].1);
    assert!(pc.contains("misc*"), "misc is marked as not averaged");
}

#[test]
fn write_outputs_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval-out");
    let r = runs();
    let files = write_outputs(&out, &r).unwrap();
    assert_eq!(files.len(), 7);
    for f in [
        "table.md",
        "table.csv",
        "results.json",
        "pr.svg",
        "pr.png",
        "measures.svg",
        "measures.png",
    ] {
        let p = out.join(f);
        assert!(
            p.is_file() && std::fs::metadata(&p).unwrap().len() > 0,
            "{f}"
        );
    }
    let png = std::fs::read(out.join("pr.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(out.join("pr.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("perfect") && svg.contains("Recall"));
    let msvg = std::fs::read_to_string(out.join("measures.svg")).unwrap();
    assert!(msvg.contains("DCG"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["micro"]["ft"], 1.0);
    assert_eq!(runs[0]["per_model"].as_array().unwrap().len(), 30);
    assert_eq!(json["recall"].as_array().unwrap().len(), 20);
    assert!(write_outputs(&out, &[]).is_err());
}

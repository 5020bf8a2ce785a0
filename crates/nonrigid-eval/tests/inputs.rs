//! `.cla` and matrix files: round trips and every error case the CLI must report.

use nonrigid_eval::{Classification, DistMatrix, EvalError, MatrixFormat};
use std::path::Path;

const GOOD: &str = "PSB 1\n2 5\n\ncat 0 3\n2\n0\n1\n\n\ndog 0 2\n4\n3\n";

fn cla_line(text: &str) -> (usize, String) {
    match Classification::parse(text, Path::new("x.cla")) {
        Err(EvalError::Cla { line, reason, .. }) => (line, reason),
        other => panic!("expected a .cla error, got {other:?}"),
    }
}

#[test]
fn cla_parses_and_round_trips() {
    let c = Classification::parse(GOOD, Path::new("g.cla")).unwrap();
    assert_eq!(c.classes.len(), 2);
    assert_eq!(c.classes[0].models, ["2", "0", "1"]);
    assert_eq!(c.classes[1].name, "dog");
    assert_eq!(c.num_models(), 5);
    let again = Classification::parse(&c.to_psb_string(), Path::new("r.cla")).unwrap();
    assert_eq!(c, again);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("w.cla");
    c.write(&p).unwrap();
    assert_eq!(Classification::read(&p).unwrap(), c);
    let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
    let cn: Vec<String> = ["x", "y"].iter().map(|s| s.to_string()).collect();
    let f = Classification::from_labels(&names, &cn, &[1, 0, 1]).unwrap();
    assert_eq!(f.classes[1].models, ["a", "c"]);
    assert!(Classification::from_labels(&names, &cn, &[1, 0, 2]).is_err());
    assert!(Classification::from_labels(&names, &cn, &[1, 0]).is_err());
}

#[test]
fn cla_errors_name_the_line() {
    // Header model count disagrees with the lists.
    let (line, r) = cla_line("PSB 1\n2 6\ncat 0 3\n2\n0\n1\ndog 0 2\n4\n3\n");
    assert_eq!(line, 2);
    assert!(r.contains("6 models") && r.contains("list 5"), "{r}");
    // A class declares more models than follow.
    let (line, r) = cla_line("PSB 1\n1 3\ncat 0 3\n2\n0\n");
    assert!(r.contains("declares 3") && line == 5, "{line} {r}");
    // A class count that swallows the next class header.
    let (line, r) = cla_line("PSB 1\n2 5\ncat 0 4\n2\n0\n1\ndog 0 2\n4\n3\n");
    assert_eq!(line, 7, "{r}");
    // A model listed twice.
    let (line, r) = cla_line("PSB 1\n2 5\ncat 0 3\n2\n0\n1\ndog 0 2\n4\n0\n");
    assert_eq!(line, 9);
    assert!(
        r.contains("'0' listed twice") && r.contains("line 5"),
        "{r}"
    );
    // Stray tokens: on a model line, and after the last class.
    let (line, _) = cla_line("PSB 1\n1 2\ncat 0 2\n2 extra\n0\n");
    assert_eq!(line, 4);
    let (line, r) = cla_line("PSB 1\n1 2\ncat 0 2\n2\n0\n\nleftover\n");
    assert_eq!(line, 7);
    assert!(r.contains("stray"), "{r}");
    // Bad headers.
    assert_eq!(cla_line("").0, 0);
    assert_eq!(cla_line("\nPSB\n").0, 2);
    assert_eq!(cla_line("PSB 1\ntwo 5\n").0, 2);
    assert_eq!(cla_line("PSB 1\n1 1\ncat 0 many\n").0, 3);
    assert_eq!(cla_line("PSB 1\n2 2\ncat 0 1\n0\ncat 0 1\n1\n").0, 5);
}

fn matrix_reason(bytes: &[u8], fmt: MatrixFormat) -> String {
    match DistMatrix::from_bytes(bytes, fmt, Path::new("m.txt")) {
        Err(EvalError::Matrix { reason, .. }) => reason,
        other => panic!("expected a matrix error, got {other:?}"),
    }
}

#[test]
fn matrix_formats_round_trip() {
    let m = DistMatrix::from_fn(4, |i, j| {
        (i as f64 - j as f64).abs() * 0.1 + 1e-9 * i as f64
    });
    let dir = tempfile::tempdir().unwrap();
    // SHREC text: exact, since each entry is written in round-trip form.
    let t = dir.path().join("m.txt");
    m.write_shrec(&t).unwrap();
    assert_eq!(DistMatrix::read(&t).unwrap(), m);
    // PSB binary: float32.
    let b = dir.path().join("m.matrix");
    m.write_psb(&b).unwrap();
    assert_eq!(std::fs::metadata(&b).unwrap().len(), 64);
    let back = DistMatrix::read(&b).unwrap();
    for (x, y) in back.data.iter().zip(&m.data) {
        assert_eq!(*x, *y as f32 as f64);
    }
    // .npy f64 and f32, C order.
    use npyz::WriterBuilder;
    let np = dir.path().join("m.npy");
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[4, 4])
        .writer(std::io::BufWriter::new(std::fs::File::create(&np).unwrap()))
        .begin_nd()
        .unwrap();
    w.extend(m.data.iter().copied()).unwrap();
    w.finish().unwrap();
    assert_eq!(DistMatrix::read(&np).unwrap(), m);
    let np32 = dir.path().join("m32.npy");
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[4, 4])
        .writer(std::io::BufWriter::new(
            std::fs::File::create(&np32).unwrap(),
        ))
        .begin_nd()
        .unwrap();
    w.extend(m.data.iter().map(|&v| v as f32)).unwrap();
    w.finish().unwrap();
    assert_eq!(DistMatrix::read_as(&np32, MatrixFormat::Npy).unwrap(), back);
    // Text with blank lines and tabs.
    let m2 =
        DistMatrix::from_bytes(b"\n0\t1\n\n2 3\n\n", MatrixFormat::Auto, Path::new("t")).unwrap();
    assert_eq!(m2.data, vec![0.0, 1.0, 2.0, 3.0]);
    let bom = DistMatrix::from_bytes(
        b"\xEF\xBB\xBF0 1\r\n2 3\r\n",
        MatrixFormat::Auto,
        Path::new("t"),
    );
    assert_eq!(bom.unwrap().data, vec![0.0, 1.0, 2.0, 3.0]);
    // Permuting reorders rows and columns together.
    let p = m.permuted(&[3, 0, 1, 2]);
    assert_eq!(p.get(0, 1), m.get(3, 0));
}

#[test]
fn matrix_errors_say_where() {
    let r = matrix_reason(b"0 1 2\n1 0 2\n", MatrixFormat::Auto);
    assert!(r.contains("not square") && r.contains("line 1"), "{r}");
    let r = matrix_reason(b"0 1\n1 x\n", MatrixFormat::Text);
    assert!(r.contains("line 2, column 2") && r.contains("'x'"), "{r}");
    let r = matrix_reason(b"0 1\nNaN 0\n", MatrixFormat::Auto);
    assert!(r.contains("row 1, column 0") && r.contains("NaN"), "{r}");
    let r = matrix_reason(b"0 inf\n1 0\n", MatrixFormat::Auto);
    assert!(r.contains("row 0, column 1") && r.contains("inf"), "{r}");
    // Binary: infinity, a length that is not whole floats, a non-square count.
    let mut bin: Vec<u8> = [0.0f32, 1.0, f32::INFINITY, 0.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let r = matrix_reason(&bin, MatrixFormat::PsbBinary);
    assert!(r.contains("row 1, column 0"), "{r}");
    bin.push(0);
    assert!(matrix_reason(&bin, MatrixFormat::PsbBinary).contains("whole number"));
    let three: Vec<u8> = [1.0f32; 3].iter().flat_map(|v| v.to_le_bytes()).collect();
    assert!(matrix_reason(&three, MatrixFormat::PsbBinary).contains("not a square"));
    // Size against the classification.
    let m = DistMatrix::from_fn(3, |_, _| 0.0);
    match m.expect_size(5, Path::new("run.txt")) {
        Err(EvalError::Matrix { reason, .. }) => {
            assert!(reason.contains("3 x 3") && reason.contains("5 models"))
        }
        other => panic!("{other:?}"),
    }
    assert!(DistMatrix::new(2, vec![0.0; 3]).is_err());
    assert!(DistMatrix::read(Path::new("/nonexistent/m.txt"))
        .unwrap_err()
        .is_bad_input());
}

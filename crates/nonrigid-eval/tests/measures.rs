//! The measures against hand-worked cases, extremes, tie rules, skip rules, row-order
//! conventions, a brute-force reference and invariance under increasing transforms.

use nonrigid_eval::pr::SAMPLES;
use nonrigid_eval::{evaluate, Classification, DistMatrix, Evaluation, Measures, RowOrder};
use proptest::prelude::*;
use std::path::Path;

const TOL: f64 = 1e-12;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < TOL
}

fn assert_measures(got: Measures, want: [f64; 5], what: &str) {
    for (k, (g, w)) in got.as_array().iter().zip(want).enumerate() {
        assert!(
            close(*g, w),
            "{what}: {} = {g}, expected {w}",
            Measures::NAMES[k]
        );
    }
}

/// Builds row q from a ranking: the i-th model of `ranking` gets distance i + 1, q itself 0.
fn from_rankings(rankings: &[Vec<usize>]) -> DistMatrix {
    let n = rankings.len();
    let mut d = vec![0.0; n * n];
    for (q, r) in rankings.iter().enumerate() {
        for (pos, &j) in r.iter().enumerate() {
            d[q * n + j] = (pos + 1) as f64;
        }
    }
    DistMatrix::new(n, d).unwrap()
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn lg(x: f64) -> f64 {
    1.0 / x.log2()
}

/// Six models, classes A = {0, 1, 2} and B = {3, 4, 5}; N = 6, so m = |C| - 1 = 2 for every
/// query, the second tier is min(2m, N-1) = 4 deep and E looks at K = min(32, N-1) = 5.
///
/// Rankings (rel in brackets) and the measures worked by hand:
///
/// q0: 1[1] 3 2[1] 4 5 -> ranks 1,3: NN 1, FT 1/2, ST 2/2 = 1, E: h = 2, P = 2/5, R = 1,
///     E = 2PR/(P+R) = 0.8/1.4 = 4/7, DCG = (1 + 1/lg3) / (1 + 1/lg2) = 0.815465
/// q1: 3 4 0[1] 2[1] 5 -> ranks 3,4: NN 0, FT 0, ST 1, E 4/7, DCG = (1/lg3 + 1/lg4)/2 = 0.565465
/// q2: all distances equal, ties by lower index: 0[1] 1[1] 3 4 5 -> ranks 1,2:
///     NN 1, FT 1, ST 1, E 4/7, DCG 1
/// q3: 0 1 2 4[1] 5[1] -> ranks 4,5: NN 0, FT 0, ST 1/2, E 4/7, DCG = (1/lg4 + 1/lg5)/2 = 0.465338
/// q4: 5[1] 3[1] 0 1 2 -> ranks 1,2: NN 1, FT 1, ST 1, E 4/7, DCG 1
/// q5: 0 3[1] 1 2 4[1] -> ranks 2,5: NN 0, FT 1/2, ST 1/2, E 4/7, DCG = (1/lg2 + 1/lg5)/2 = 0.715338
///
/// Micro: NN 3/6, FT 3/6, ST 5/6, E 4/7, DCG = sum/6 = 0.760268.
/// Class A: NN 2/3, FT 1/2, ST 1, DCG = (0.815465 + 0.565465 + 1)/3; class B: NN 1/3, FT 1/2,
/// ST 2/3, DCG = (0.465338 + 1 + 0.715338)/3.
/// PR (points at recall 1/2 and 1): q0 (1, 2/3), q1 (1/3, 1/2), q2 (1, 1), q3 (1/4, 2/5),
/// q4 (1, 1), q5 (1/2, 2/5). With m = 2 a sample at recall j/20 exists for j >= 10; at 0.75 it
/// is the mean of the two points. Micro at 1.0: (2/3 + 1/2 + 1 + 2/5 + 1 + 2/5)/6.
fn six() -> (DistMatrix, Vec<usize>, Vec<String>) {
    let mut m = from_rankings(&[
        vec![1, 3, 2, 4, 5],
        vec![3, 4, 0, 2, 5],
        vec![0, 1, 3, 4, 5],
        vec![0, 1, 2, 4, 5],
        vec![5, 3, 0, 1, 2],
        vec![0, 3, 1, 2, 4],
    ]);
    for j in 0..6 {
        if j != 2 {
            m.data[2 * 6 + j] = 1.0; // q2: every other model ties
        }
    }
    (m, vec![0, 0, 0, 1, 1, 1], names(&["A", "B"]))
}

#[test]
fn six_models_by_hand() {
    let (m, class_of, cn) = six();
    let ev = evaluate(&m, &class_of, &cn);
    let e = 4.0 / 7.0;
    let dcg = [
        (1.0 + lg(3.0)) / 2.0,
        (lg(3.0) + lg(4.0)) / 2.0,
        1.0,
        (lg(4.0) + lg(5.0)) / 2.0,
        1.0,
        (1.0 + lg(5.0)) / 2.0,
    ];
    let want = [
        [1.0, 0.5, 1.0, e, dcg[0]],
        [0.0, 0.0, 1.0, e, dcg[1]],
        [1.0, 1.0, 1.0, e, dcg[2]],
        [0.0, 0.0, 0.5, e, dcg[3]],
        [1.0, 1.0, 1.0, e, dcg[4]],
        [0.0, 0.5, 0.5, e, dcg[5]],
    ];
    for (q, w) in want.iter().enumerate() {
        assert!(ev.per_model[q].counted);
        assert_measures(ev.per_model[q].measures.unwrap(), *w, &format!("q{q}"));
    }
    let dsum: f64 = dcg.iter().sum();
    assert_measures(
        ev.micro.unwrap(),
        [0.5, 0.5, 5.0 / 6.0, e, dsum / 6.0],
        "micro",
    );
    let a = ev.per_class[0].measures.unwrap();
    assert_measures(
        a,
        [2.0 / 3.0, 0.5, 1.0, e, (dcg[0] + dcg[1] + 1.0) / 3.0],
        "A",
    );
    let b = ev.per_class[1].measures.unwrap();
    assert_measures(
        b,
        [1.0 / 3.0, 0.5, 2.0 / 3.0, e, (dcg[3] + 1.0 + dcg[5]) / 3.0],
        "B",
    );
    let mac = ev.macro_avg.unwrap();
    for k in 0..5 {
        assert!(close(
            mac.as_array()[k],
            (a.as_array()[k] + b.as_array()[k]) / 2.0
        ));
    }
    // PR of q0: undefined below recall 1/2, then 1 at 0.5, 5/6 at 0.75, 2/3 at 1.
    let pr0 = ev.per_model[0].pr;
    assert!(pr0[..9].iter().all(Option::is_none));
    assert!(close(pr0[9].unwrap(), 1.0));
    assert!(close(pr0[14].unwrap(), 5.0 / 6.0));
    assert!(close(pr0[19].unwrap(), 2.0 / 3.0));
    let at1 = (2.0 / 3.0 + 0.5 + 1.0 + 0.4 + 1.0 + 0.4) / 6.0;
    assert!(close(ev.pr_micro[19].unwrap(), at1));
    let at05 = (1.0 + 1.0 / 3.0 + 1.0 + 0.25 + 1.0 + 0.5) / 6.0;
    assert!(close(ev.pr_micro[9].unwrap(), at05));
    assert!(ev.pr_micro[0].is_none());
    // E ceiling with m = 2, K = 5: h = 2, P = 2/5, R = 1 -> 4/7.
    assert!(close(ev.e_ceiling_micro.unwrap(), e));
}

#[test]
fn ties_break_by_lower_row_index() {
    // Row 3 of the six-model case ranks 0 1 2 4 5, exactly the index order: an all-equal row
    // must give the same results. Making row 3's distances equal must change nothing.
    let (mut m, class_of, cn) = six();
    let before = evaluate(&m, &class_of, &cn);
    for j in 0..6 {
        if j != 3 {
            m.data[3 * 6 + j] = 7.5;
        }
    }
    let after = evaluate(&m, &class_of, &cn);
    assert_eq!(before.per_model[3], after.per_model[3]);
    // A relevant model tied with an irrelevant one of lower index ranks after it: q0 with
    // d(0,3) = d(0,1) puts 1 second.
    let (mut m, class_of, cn) = six();
    m.data[3] = m.data[1];
    let ev = evaluate(&m, &class_of, &cn);
    assert_eq!(
        ev.per_model[0].measures.unwrap().nn,
        1.0,
        "1 has the lower index"
    );
    m.data[1] = 2.0;
    m.data[3] = 2.0;
    m.data[2] = 1.5; // now 2 (relevant) is first
    let ev = evaluate(&m, &class_of, &cn);
    assert_eq!(ev.per_model[0].measures.unwrap().nn, 1.0);
    // -0 and +0 tie, as psbTable's == has it.
    let (mut m, class_of, cn) = six();
    m.data[6 + 3] = -0.0;
    m.data[6 + 4] = 0.0;
    m.data[6] = 0.0; // q1: 0 (relevant, index 0) ties with 3 and 4 and wins on index
    let ev = evaluate(&m, &class_of, &cn);
    assert_eq!(ev.per_model[1].measures.unwrap().nn, 1.0);
}

/// `classes` classes of `per` models, labels interleaved so classes are not contiguous rows.
fn labels(classes: usize, per: usize) -> (Vec<usize>, Vec<String>) {
    let class_of = (0..classes * per)
        .map(|i| (i * 7 + i / classes) % classes)
        .collect();
    (class_of, (0..classes).map(|c| format!("c{c}")).collect())
}

#[test]
fn perfect_matrix_scores_one_and_e_reaches_its_ceiling() {
    let (class_of, cn) = labels(4, 24);
    let n = class_of.len();
    let m = DistMatrix::from_fn(n, |i, j| (class_of[i] != class_of[j]) as u8 as f64);
    let ev = evaluate(&m, &class_of, &cn);
    let ceiling: f64 = 2.0 * (23.0 / 32.0) / (1.0 + 23.0 / 32.0);
    assert!((ceiling - 0.8364).abs() < 5e-5);
    let mic = ev.micro.unwrap();
    assert_measures(mic, [1.0, 1.0, 1.0, ceiling, 1.0], "perfect micro");
    assert_measures(
        ev.macro_avg.unwrap(),
        [1.0, 1.0, 1.0, ceiling, 1.0],
        "perfect macro",
    );
    assert!(close(ev.e_ceiling_micro.unwrap(), ceiling));
    assert!(ev.pr_micro.iter().all(|p| close(p.unwrap(), 1.0)));
    assert_eq!(ev.counted_models, n);
}

#[test]
fn reversed_matrix_scores_the_worst_possible() {
    let (class_of, cn) = labels(4, 24);
    let n = class_of.len();
    let m = DistMatrix::from_fn(n, |i, j| (class_of[i] == class_of[j]) as u8 as f64);
    let ev = evaluate(&m, &class_of, &cn);
    // The 72 others come first, the 23 relevant at ranks 73..=95.
    let dcg: f64 = (73..=95).map(|r| lg(r as f64)).sum::<f64>()
        / (1.0 + (2..=23).map(|i| lg(i as f64)).sum::<f64>());
    assert_measures(ev.micro.unwrap(), [0.0, 0.0, 0.0, 0.0, dcg], "reversed");
    // Precision at recall j/23 is j/(72 + j); at recall 1 it is 23/95.
    assert!(close(ev.pr_micro[19].unwrap(), 23.0 / 95.0));
}

#[test]
fn small_and_misc_classes_are_skipped_in_averages() {
    // Rows: A = {0,1,2}, B (size 2) = {3,4}, C (size 1) = {5}, misc = {6,7,8}.
    let class_of = vec![0, 0, 0, 1, 1, 2, 3, 3, 3];
    let cn = names(&["A", "B", "C", "misc"]);
    let n = class_of.len();
    // Distances: |i - j|, so neighbours by index come first.
    let m = DistMatrix::from_fn(n, |i, j| (i as f64 - j as f64).abs());
    let ev = evaluate(&m, &class_of, &cn);
    assert_eq!(ev.counted_models, 3);
    assert_eq!(ev.counted_classes, 1);
    assert!(
        ev.per_model[5].measures.is_none(),
        "a class of one has nothing relevant"
    );
    assert!(ev.per_model[3].measures.is_some() && !ev.per_model[3].counted);
    assert!(ev.per_model[6].measures.is_some() && !ev.per_model[6].counted);
    assert!(!ev.per_class[1].counted && !ev.per_class[2].counted && !ev.per_class[3].counted);
    // Micro and macro are then the mean over A's three models alone.
    let a: Vec<[f64; 5]> = (0..3)
        .map(|q| ev.per_model[q].measures.unwrap().as_array())
        .collect();
    let (mic, mac) = (
        ev.micro.unwrap().as_array(),
        ev.macro_avg.unwrap().as_array(),
    );
    for (k, (x, y)) in mic.iter().zip(mac).enumerate() {
        let mean = (a[0][k] + a[1][k] + a[2][k]) / 3.0;
        assert!(close(*x, mean) && close(y, mean));
    }
    // q3 (B, m = 1): rank of 4 is 2 (3 ties 2 and 4 at distance 1; 2 has the lower index).
    let b = ev.per_model[3].measures.unwrap();
    assert_eq!((b.nn, b.ft, b.st), (0.0, 0.0, 1.0));
    // Nothing counted: averages are None rather than NaN.
    let ev = evaluate(&m, &class_of, &names(&["misc", "B", "C", "misc2"]));
    // Class 0 is now `misc` and class 3 `misc2`: only the exact name is dropped.
    assert_eq!(ev.counted_classes, 1);
    assert!(ev.per_class[3].counted && !ev.per_class[0].counted);
    let ev = evaluate(&m, &[0; 9], &names(&["misc"]));
    assert!(ev.micro.is_none() && ev.macro_avg.is_none());
}

#[test]
fn psb_and_shrec_row_orders_agree_after_permuting() {
    // The .cla lists ids out of numeric order (and "10" must sort after "9").
    let text = "PSB 1\n3 12\n\nx 0 4\n10\n3\n7\n0\n\ny 0 4\n1\n9\n4\n11\ny2 y 4\n2\n8\n5\n6\n";
    let cla = Classification::parse(text, Path::new("t.cla")).unwrap();
    let id = cla.labels(RowOrder::Id);
    let ids: Vec<usize> = id.names.iter().map(|s| s.parse().unwrap()).collect();
    assert_eq!(ids, (0..12).collect::<Vec<_>>());
    let by_cla = cla.labels(RowOrder::Cla);
    assert_eq!(by_cla.names[0], "10");
    // Position in id order of each row in .cla order.
    let pos: Vec<usize> = by_cla
        .names
        .iter()
        .map(|nm| id.names.iter().position(|x| x == nm).unwrap())
        .collect();
    // Distinct entries (ties would break by row index, which differs between the orders).
    let g = |a: usize, b: usize| {
        (a * 12 + b) as f64 * if (a + b).is_multiple_of(2) { 1.0 } else { -1.0 }
    };
    let m_id = DistMatrix::from_fn(12, |i, j| g(ids[i], ids[j]));
    let m_cla = m_id.permuted(&pos);
    let a = evaluate(&m_id, &id.class_of, &id.class_names);
    let b = evaluate(&m_cla, &by_cla.class_of, &by_cla.class_names);
    // Averages sum in a different order: equal up to rounding.
    let near = |x: Option<Measures>, y: Option<Measures>| {
        let (x, y) = (x.unwrap().as_array(), y.unwrap().as_array());
        x.iter().zip(y).all(|(p, q)| close(*p, q))
    };
    assert!(near(a.micro, b.micro));
    assert!(near(a.macro_avg, b.macro_avg));
    for (ca, cb) in a.per_class.iter().zip(&b.per_class) {
        assert_eq!((&ca.name, ca.size), (&cb.name, cb.size));
        assert!(near(ca.measures, cb.measures));
    }
    for (p, q) in a.pr_micro.iter().zip(&b.pr_micro) {
        assert_eq!(p.is_some(), q.is_some());
        assert!(p.zip(*q).is_none_or(|(p, q)| close(p, q)));
    }
    for (k, &p) in pos.iter().enumerate() {
        assert_eq!(a.per_model[p], b.per_model[k]);
    }
}

/// A brute-force psbTable: full sort per row, then the definitions literally.
fn reference(m: &DistMatrix, class_of: &[usize]) -> Vec<Option<Measures>> {
    let n = m.n;
    (0..n)
        .map(|q| {
            let c = class_of[q];
            let size = class_of.iter().filter(|&&x| x == c).count();
            let mm = size - 1;
            if mm == 0 {
                return None;
            }
            let mut others: Vec<usize> = (0..n).filter(|&j| j != q).collect();
            others.sort_by(|&a, &b| {
                m.get(q, a)
                    .partial_cmp(&m.get(q, b))
                    .unwrap()
                    .then(a.cmp(&b))
            });
            let rel: Vec<f64> = others
                .iter()
                .map(|&j| (class_of[j] == c) as u8 as f64)
                .collect();
            let top = |t: usize| rel[..t].iter().sum::<f64>();
            let k = 32.min(n - 1);
            let h = top(k);
            let (p, r) = (h / k as f64, h / mm as f64);
            let mut dcg = rel[0];
            for i in 2..n {
                dcg += rel[i - 1] / (i as f64).log2();
            }
            let ideal = 1.0 + (2..=mm).map(|i| 1.0 / (i as f64).log2()).sum::<f64>();
            Some(Measures {
                nn: rel[0],
                ft: top(mm) / mm as f64,
                st: top((2 * mm).min(n - 1)) / mm as f64,
                e: if h == 0.0 { 0.0 } else { 2.0 * p * r / (p + r) },
                dcg: dcg / ideal,
            })
        })
        .collect()
}

#[test]
fn large_classes_match_the_reference_too() {
    // Classes of 80 and 70 (m > 64 takes the binary-search path), entries with many ties.
    let n = 150;
    let class_of: Vec<usize> = (0..n).map(|i| (i % 15 < 8) as usize).collect();
    let cn = names(&["a", "b"]);
    let m = DistMatrix::from_fn(n, |i, j| ((i * 37 + j * 11) % 13) as f64 - 6.0);
    let ev = evaluate(&m, &class_of, &cn);
    for (q, want) in reference(&m, &class_of).into_iter().enumerate() {
        let (g, w) = (ev.per_model[q].measures.unwrap(), want.unwrap());
        for k in 0..5 {
            assert!(
                close(g.as_array()[k], w.as_array()[k]),
                "q{q} {}",
                Measures::NAMES[k]
            );
        }
    }
}

fn same(a: &Evaluation, b: &Evaluation) -> bool {
    a == b
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn matches_brute_force_reference(
        n in 3usize..40,
        seed in any::<u64>(),
        classes in 1usize..6,
    ) {
        // Small integer entries make ties common.
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as usize };
        let class_of: Vec<usize> = (0..n).map(|_| next() % classes).collect();
        let cn: Vec<String> = (0..classes).map(|c| format!("c{c}")).collect();
        // Negative entries and -0 (which must tie with +0) exercise the key mapping.
        let data: Vec<f64> = (0..n * n)
            .map(|_| match next() % 9 {
                7 => -0.0,
                8 => 0.25e-300,
                v => v as f64 - 3.0,
            })
            .collect();
        let m = DistMatrix::new(n, data).unwrap();
        let ev = evaluate(&m, &class_of, &cn);
        for (q, want) in reference(&m, &class_of).into_iter().enumerate() {
            match (ev.per_model[q].measures, want) {
                (None, None) => {}
                (Some(g), Some(w)) => for k in 0..5 {
                    prop_assert!((g.as_array()[k] - w.as_array()[k]).abs() < 1e-12, "q{} {}", q, Measures::NAMES[k]);
                },
                (g, w) => prop_assert!(false, "q{}: {:?} vs {:?}", q, g, w),
            }
        }
    }

    #[test]
    fn unchanged_under_strictly_increasing_transforms(
        n in 3usize..30,
        entries in proptest::collection::vec(0u8..9, 900),
        labels in proptest::collection::vec(0usize..4, 30),
        which in 0usize..3,
    ) {
        let class_of = labels[..n].to_vec();
        let cn: Vec<String> = (0..4).map(|c| format!("c{c}")).collect();
        let data: Vec<f64> = entries[..n * n].iter().map(|&x| x as f64).collect();
        let f = |x: f64| match which {
            0 => 3.0 * x - 10.0,
            1 => x * x * x + x,
            _ => x.exp(),
        };
        let a = DistMatrix::new(n, data.clone()).unwrap();
        let b = DistMatrix::new(n, data.into_iter().map(f).collect()).unwrap();
        let ea = evaluate(&a, &class_of, &cn);
        let eb = evaluate(&b, &class_of, &cn);
        prop_assert!(same(&ea, &eb));
    }
}

#[test]
fn pr_samples_interpolate_linearly_between_points() {
    use nonrigid_eval::pr::resample;
    // m = 4: points at recall 0.25, 0.5, 0.75, 1 with precision 1, 0.5, 0.6, 0.4.
    let r = resample(&[1.0, 0.5, 0.6, 0.4]);
    assert_eq!(r.len(), SAMPLES);
    assert!(r[..4].iter().all(Option::is_none), "below recall 1/4");
    assert!(close(r[4].unwrap(), 1.0)); // 0.25
    assert!(close(r[5].unwrap(), 1.0 - 0.2 * 0.5)); // 0.30: a fifth of the way to 0.5
    assert!(close(r[9].unwrap(), 0.5)); // 0.5
    assert!(close(r[12].unwrap(), 0.5 + 0.6 * 0.1)); // 0.65
    assert!(close(r[19].unwrap(), 0.4));
    // m = 23 (SHREC'15): every sample defined.
    assert!(resample(&[0.5; 23]).iter().all(|p| close(p.unwrap(), 0.5)));
}

#[test]
fn mismatched_labels_are_an_error() {
    let m = DistMatrix::from_fn(3, |i, j| (i + j) as f64);
    assert!(nonrigid_eval::try_evaluate(&m, &[0, 0], &names(&["a"])).is_err());
    assert!(nonrigid_eval::try_evaluate(&m, &[0, 0, 1], &names(&["a"])).is_err());
}

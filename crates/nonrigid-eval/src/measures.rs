//! The retrieval measures of the Princeton Shape Benchmark's psbTable (Shilane, Min, Kazhdan,
//! Funkhouser, "The Princeton Shape Benchmark", SMI 2004, section 4), which the SHREC tracks
//! report (Lian et al., SHREC'15 non-rigid track, section 3 and Table 1).
//!
//! For a query q of class C (|C| counts q), the other N - 1 models are ranked by ascending
//! dissimilarity, ties broken by lower row index, q excluded; rel_i = 1 if the i-th is in C and
//! m = |C| - 1:
//!
//! - NN = rel_1
//! - FT = sum_{i <= m} rel_i / m
//! - ST = sum_{i <= min(2m, N-1)} rel_i / m (a recall, as psbTable computes it)
//! - E = 2PR / (P + R) over the top K = min(32, N-1): P = h/K, R = h/m, E = 0 when h = 0
//! - DCG = (rel_1 + sum_{i=2}^{N-1} rel_i / log2 i) / (1 + sum_{i=2}^{m} 1 / log2 i)
//!
//! Averages: micro over models (SHREC'15's Table 1), macro over classes. As psbTable does,
//! classes of two or fewer models and the class named `misc` take no part in the averages (their
//! models still count as retrieved, non-relevant items for the others).
//!
//! Hand-written (no crate computes psbTable's measures). Rather than sorting each row, the
//! m relevant items are sorted and every other item is placed among them (a vectorised count
//! for m <= 64, a binary search above); the ranks of the relevant items, which are all the
//! measures need, come out identical to a full sort with the same tie rule, without sorting
//! the N - 1 others. Queries run in parallel (rayon).

use crate::pr::{mean_curve, resample, SAMPLES};
use crate::DistMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// psbTable's class-size cutoff: classes of at most this many models are not averaged.
pub const CUTOFF: usize = 2;
/// psbTable's E-measure depth.
pub const E_DEPTH: usize = 32;
/// psbTable's name of the class that is not evaluated.
pub const MISC_CLASS: &str = "misc";

/// The five scalar measures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measures {
    /// Nearest neighbour.
    pub nn: f64,
    /// First tier.
    pub ft: f64,
    /// Second tier.
    pub st: f64,
    /// E-measure.
    pub e: f64,
    /// Discounted cumulative gain.
    pub dcg: f64,
}

impl Measures {
    /// The measures in table order (NN, FT, ST, E, DCG).
    pub fn as_array(&self) -> [f64; 5] {
        [self.nn, self.ft, self.st, self.e, self.dcg]
    }

    /// Names of the measures in table order.
    pub const NAMES: [&'static str; 5] = ["NN", "FT", "ST", "E", "DCG"];

    fn mean<'a>(items: impl IntoIterator<Item = &'a Measures>) -> Option<Measures> {
        let mut s = [0.0; 5];
        let mut k = 0usize;
        for m in items {
            for (a, b) in s.iter_mut().zip(m.as_array()) {
                *a += b;
            }
            k += 1;
        }
        (k > 0).then(|| {
            let d = k as f64;
            Measures {
                nn: s[0] / d,
                ft: s[1] / d,
                st: s[2] / d,
                e: s[3] / d,
                dcg: s[4] / d,
            }
        })
    }
}

/// Results for one query (one matrix row).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelResult {
    /// Model id, when the caller gave names ([`Evaluation::set_model_names`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Class index.
    pub class: usize,
    /// Whether this model takes part in the averages (class larger than [`CUTOFF`], not `misc`).
    pub counted: bool,
    /// The measures; `None` when the class has no other member (nothing is relevant).
    pub measures: Option<Measures>,
    /// The largest E this query could reach (all of the top K relevant as far as possible).
    pub e_ceiling: Option<f64>,
    /// Precision at recall 0.05, ..., 1.00 (`None` below the first attainable recall).
    pub pr: [Option<f64>; SAMPLES],
}

/// Results for one class: the mean over its models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassResult {
    /// Class name.
    pub name: String,
    /// Number of models.
    pub size: usize,
    /// Whether the class takes part in the averages.
    pub counted: bool,
    /// Mean measures over the class's models (`None` for a class of one).
    pub measures: Option<Measures>,
    /// Mean E ceiling over the class's models.
    pub e_ceiling: Option<f64>,
    /// Mean precision-recall curve over the class's models.
    pub pr: [Option<f64>; SAMPLES],
}

/// Everything computed for one dissimilarity matrix.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Per model (matrix row).
    pub per_model: Vec<ModelResult>,
    /// Per class, in class order.
    pub per_class: Vec<ClassResult>,
    /// Micro average (over counted models); `None` if no model is counted.
    pub micro: Option<Measures>,
    /// Macro average (over counted classes); `None` if no class is counted.
    #[serde(rename = "macro")]
    pub macro_avg: Option<Measures>,
    /// Micro average of the E ceilings.
    pub e_ceiling_micro: Option<f64>,
    /// Macro average of the E ceilings.
    pub e_ceiling_macro: Option<f64>,
    /// Micro-averaged precision at recall 0.05, ..., 1.00.
    pub pr_micro: [Option<f64>; SAMPLES],
    /// Macro-averaged precision at recall 0.05, ..., 1.00.
    pub pr_macro: [Option<f64>; SAMPLES],
    /// Number of models counted in the micro average.
    pub counted_models: usize,
    /// Number of classes counted in the macro average.
    pub counted_classes: usize,
}

/// Which average a table or chart shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Averaging {
    /// Over models (SHREC'15 Table 1, psbTable's default).
    #[default]
    Micro,
    /// Over classes (psbTable `-macro`).
    Macro,
}

impl Evaluation {
    /// Names the models (row order), so `results.json` lists each model's id with its measures.
    pub fn set_model_names(&mut self, names: &[String]) {
        for (r, n) in self.per_model.iter_mut().zip(names) {
            r.name = Some(n.clone());
        }
    }

    /// The chosen average of the measures.
    pub fn average(&self, a: Averaging) -> Option<Measures> {
        match a {
            Averaging::Micro => self.micro,
            Averaging::Macro => self.macro_avg,
        }
    }

    /// The chosen average of the E ceiling.
    pub fn e_ceiling(&self, a: Averaging) -> Option<f64> {
        match a {
            Averaging::Micro => self.e_ceiling_micro,
            Averaging::Macro => self.e_ceiling_macro,
        }
    }

    /// The chosen average PR curve.
    pub fn pr(&self, a: Averaging) -> &[Option<f64>; SAMPLES] {
        match a {
            Averaging::Micro => &self.pr_micro,
            Averaging::Macro => &self.pr_macro,
        }
    }
}

/// The largest E-measure a query with m other class members can reach among N models.
pub fn e_ceiling(m: usize, n: usize) -> Option<f64> {
    let k = E_DEPTH.min(n.saturating_sub(1));
    if m == 0 || k == 0 {
        return None;
    }
    let h = m.min(k) as f64;
    let (p, r) = (h / k as f64, h / m as f64);
    Some(2.0 * p * r / (p + r))
}

/// Whether a class of this name and size takes part in the averages.
pub fn is_counted(name: &str, size: usize) -> bool {
    size > CUTOFF && name != MISC_CLASS
}

/// Number of relevant entries ranked before entry (v, j): those of smaller value, then those
/// of equal value and lower row (psbTable's tie rule). `vals` is sorted ascending, `idx` holds
/// the rows in the same order (equal values by increasing row). A count of the smaller values,
/// then a walk over the (rare) equal values: this is the hot loop of the whole evaluation, run
/// N times per query. Values must be NaN-free (the matrix readers ensure it);
/// -0 and +0 compare equal, as psbTable's `==` has it.
#[inline]
fn count_before(vals: &[f64], idx: &[usize], v: f64, j: usize) -> usize {
    let m = vals.len();
    // Small classes (SHREC's 24): count the smaller values in a straight, vectorisable loop.
    // A binary search's compare outcome is random, and LLVM compiles it to a branch that
    // mispredicts half the time (measured: three times slower at m = 23).
    let mut pos = if m <= LINEAR_MAX {
        vals.iter().map(|&x| (x < v) as usize).sum::<usize>()
    } else {
        vals.partition_point(|&x| x < v)
    };
    while pos < m && vals[pos] == v && idx[pos] < j {
        pos += 1;
    }
    pos
}

/// The 1-based ranks, among the other N - 1 models, of the members of q's class (q excluded),
/// in increasing order. The other arguments are scratch buffers.
fn relevant_ranks(row: &[f64], q: usize, members: &[usize], scratch: &mut Scratch) {
    let Scratch {
        pairs,
        vals,
        idx,
        counts,
        ranks,
    } = scratch;
    pairs.clear();
    pairs.extend(
        members
            .iter()
            .filter(|&&j| j != q)
            .map(|&j| (row[j] + 0.0, j)),
    );
    // Ties by row: psbTable's order among the relevant items themselves.
    pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    vals.clear();
    vals.extend(pairs.iter().map(|p| p.0));
    idx.clear();
    idx.extend(pairs.iter().map(|p| p.1));
    let m = vals.len();
    counts.clear();
    counts.resize(m + 1, 0);
    // Every entry, relevant or not, is placed among the relevant ones; no class test in the
    // loop. Relevant item k lands at its own position k and q somewhere: both are taken out
    // below, leaving counts[p] = number of other-class models between relevant p-1 and p.
    for (j, &v) in row.iter().enumerate() {
        counts[count_before(vals, idx, v + 0.0, j)] += 1;
    }
    for c in counts.iter_mut().take(m) {
        *c -= 1;
    }
    counts[count_before(vals, idx, row[q] + 0.0, q)] -= 1;
    ranks.clear();
    let mut before = 0;
    for (k, &cnt) in counts.iter().take(m).enumerate() {
        before += cnt;
        ranks.push(k + 1 + before);
    }
}

/// Largest class (other members) for which [`count_before`] scans instead of searching.
const LINEAR_MAX: usize = 64;

/// Per-thread buffers of [`relevant_ranks`].
#[derive(Default)]
struct Scratch {
    pairs: Vec<(f64, usize)>,
    vals: Vec<f64>,
    idx: Vec<usize>,
    counts: Vec<usize>,
    ranks: Vec<usize>,
}

/// The measures and PR samples of one query from the ranks of its relevant models.
fn measures_from_ranks(ranks: &[usize], n: usize) -> (Measures, [Option<f64>; SAMPLES]) {
    let m = ranks.len();
    let mf = m as f64;
    let second = (2 * m).min(n - 1);
    let k = E_DEPTH.min(n - 1);
    let (mut ft, mut st, mut h, mut dcg) = (0usize, 0usize, 0usize, 0.0);
    let mut precision = Vec::with_capacity(m);
    for (j, &r) in ranks.iter().enumerate() {
        ft += (r <= m) as usize;
        st += (r <= second) as usize;
        h += (r <= k) as usize;
        dcg += if r == 1 { 1.0 } else { 1.0 / (r as f64).log2() };
        precision.push((j + 1) as f64 / r as f64);
    }
    let ideal: f64 = 1.0 + (2..=m).map(|i| 1.0 / (i as f64).log2()).sum::<f64>();
    let e = if h == 0 {
        0.0
    } else {
        let (p, r) = (h as f64 / k as f64, h as f64 / mf);
        2.0 * p * r / (p + r)
    };
    let meas = Measures {
        nn: (ranks[0] == 1) as u8 as f64,
        ft: ft as f64 / mf,
        st: st as f64 / mf,
        e,
        dcg: dcg / ideal,
    };
    (meas, resample(&precision))
}

/// Evaluates a dissimilarity matrix: row and column i are the model of class `class_of[i]`
/// (an index into `class_names`). Every measure per model, per class, micro and macro, and the
/// PR curves. Panics if `class_of` does not have one entry per row or names a class that does
/// not exist; [`try_evaluate`] returns an error instead.
pub fn evaluate(matrix: &DistMatrix, class_of: &[usize], class_names: &[String]) -> Evaluation {
    match try_evaluate(matrix, class_of, class_names) {
        Ok(e) => e,
        Err(e) => panic!("evaluate: {e}"),
    }
}

/// [`evaluate`], with an error for labels that do not fit the matrix.
pub fn try_evaluate(
    matrix: &DistMatrix,
    class_of: &[usize],
    class_names: &[String],
) -> crate::Result<Evaluation> {
    let n = matrix.n;
    if class_of.len() != n || matrix.data.len() != n * n {
        return Err(crate::EvalError::Input(format!(
            "matrix is {n} x {n} ({} entries) but there are {} labels",
            matrix.data.len(),
            class_of.len()
        )));
    }
    if let Some(&bad) = class_of.iter().find(|&&c| c >= class_names.len()) {
        return Err(crate::EvalError::Input(format!(
            "label {bad} but only {} classes",
            class_names.len()
        )));
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); class_names.len()];
    for (i, &c) in class_of.iter().enumerate() {
        members[c].push(i);
    }
    let counted_class: Vec<bool> = class_names
        .iter()
        .zip(&members)
        .map(|(name, mem)| is_counted(name, mem.len()))
        .collect();

    let per_model: Vec<ModelResult> = (0..n)
        .into_par_iter()
        .map_init(Scratch::default, |scratch, q| {
            let c = class_of[q];
            relevant_ranks(matrix.row(q), q, &members[c], scratch);
            let ranks = &scratch.ranks;
            let (measures, pr) = if ranks.is_empty() {
                (None, [None; SAMPLES])
            } else {
                let (m, pr) = measures_from_ranks(ranks, n);
                (Some(m), pr)
            };
            ModelResult {
                name: None,
                class: c,
                counted: counted_class[c],
                measures,
                e_ceiling: e_ceiling(ranks.len(), n),
                pr,
            }
        })
        .collect();

    let per_class: Vec<ClassResult> = class_names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let rows = || members[c].iter().map(|&i| &per_model[i]);
            let ceil: Vec<f64> = rows().filter_map(|r| r.e_ceiling).collect();
            ClassResult {
                name: name.clone(),
                size: members[c].len(),
                counted: counted_class[c],
                measures: Measures::mean(rows().filter_map(|r| r.measures.as_ref())),
                e_ceiling: mean(&ceil),
                pr: mean_curve(rows().map(|r| &r.pr)),
            }
        })
        .collect();

    let counted_models: Vec<&ModelResult> = per_model.iter().filter(|r| r.counted).collect();
    let counted_classes: Vec<&ClassResult> = per_class.iter().filter(|c| c.counted).collect();
    let cm: Vec<f64> = counted_models.iter().filter_map(|r| r.e_ceiling).collect();
    let cc: Vec<f64> = counted_classes.iter().filter_map(|c| c.e_ceiling).collect();
    Ok(Evaluation {
        micro: Measures::mean(counted_models.iter().filter_map(|r| r.measures.as_ref())),
        macro_avg: Measures::mean(counted_classes.iter().filter_map(|c| c.measures.as_ref())),
        e_ceiling_micro: mean(&cm),
        e_ceiling_macro: mean(&cc),
        pr_micro: mean_curve(counted_models.iter().map(|r| &r.pr)),
        pr_macro: mean_curve(counted_classes.iter().map(|c| &c.pr)),
        counted_models: counted_models.len(),
        counted_classes: counted_classes.len(),
        per_model,
        per_class,
    })
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

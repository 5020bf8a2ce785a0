//! Which matrix row is which model.
//!
//! Two conventions exist. The SHREC tracks (e.g. Lian et al., "SHREC'15 Track: Non-rigid 3D
//! Shape Retrieval", 3DOR 2015) number their models `T0 .. T(N-1)` and row `i` of a submitted
//! matrix is model `T<i>`: rows follow the ids in increasing order, whatever order the `.cla`
//! lists them in. psbTable (Princeton Shape Benchmark, Shilane et al. 2004) instead takes rows in
//! the order the `.cla` lists the models. [`RowOrder::Id`] is the first (our default), with ids
//! that are all digits compared as numbers and placed before any other id, which compare as
//! strings; [`RowOrder::Cla`] is the second.

use crate::cla::Classification;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// How matrix rows map to the models of a classification.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RowOrder {
    /// SHREC convention: row k is the model with the k-th smallest id.
    #[default]
    Id,
    /// PSB convention: rows in the order the `.cla` lists the models.
    Cla,
}

/// Per-row labels: the model id and class of every matrix row.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Labels {
    /// Model id of each row.
    pub names: Vec<String>,
    /// Class index (into `class_names`) of each row.
    pub class_of: Vec<usize>,
    /// Class names, in `.cla` order.
    pub class_names: Vec<String>,
}

/// Compares two model ids the SHREC way: all-digit ids numerically (then by text, so `07`
/// and `7` still have a fixed order), before all other ids, which compare as strings.
pub fn compare_ids(a: &str, b: &str) -> Ordering {
    fn num(s: &str) -> Option<&str> {
        if !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit()) {
            // Compare digit strings by value without overflow: strip zeros, then length, then text.
            Some(s.trim_start_matches('0'))
        } else {
            None
        }
    }
    match (num(a), num(b)) {
        (Some(x), Some(y)) => x
            .len()
            .cmp(&y.len())
            .then_with(|| x.cmp(y))
            .then_with(|| a.cmp(b)),
        (Some(_), None) => Ordering::Less,
        (None, Some(_)) => Ordering::Greater,
        (None, None) => a.cmp(b),
    }
}

/// The permutation that sorts `names` by [`compare_ids`]: `perm[k]` is the index of the model
/// with the k-th smallest id.
pub fn id_order(names: &[String]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..names.len()).collect();
    idx.sort_by(|&i, &j| compare_ids(&names[i], &names[j]));
    idx
}

impl Classification {
    /// The label of every matrix row under `order`.
    pub fn labels(&self, order: RowOrder) -> Labels {
        let mut names = Vec::with_capacity(self.num_models());
        let mut class_of = Vec::with_capacity(self.num_models());
        for (ci, c) in self.classes.iter().enumerate() {
            for m in &c.models {
                names.push(m.clone());
                class_of.push(ci);
            }
        }
        if order == RowOrder::Id {
            let perm = id_order(&names);
            names = perm.iter().map(|&i| names[i].clone()).collect();
            class_of = perm.iter().map(|&i| class_of[i]).collect();
        }
        Labels {
            names,
            class_of,
            class_names: self.classes.iter().map(|c| c.name.clone()).collect(),
        }
    }
}

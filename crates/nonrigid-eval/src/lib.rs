//! Retrieval evaluation exactly as the Princeton Shape Benchmark defines it (Shilane, Min,
//! Kazhdan, Funkhouser, "The Princeton Shape Benchmark", SMI 2004; psbTable and psbPlot), which
//! the SHREC'15 non-rigid track reports (Lian et al., 3DOR 2015, section 3, Table 1, Figures 8
//! and 9): NN, FT, ST, E, DCG and precision-recall curves, per model, per class, micro and macro
//! averaged, with tables and charts.
//!
//! ```
//! use nonrigid_eval::{evaluate, Classification, DistMatrix, RowOrder};
//! use std::path::Path;
//! let cla = Classification::parse(
//!     "PSB 1\n2 6\nA 0 3\n0\n1\n2\nB 0 3\n3\n4\n5\n",
//!     Path::new("demo.cla"),
//! ).unwrap();
//! let labels = cla.labels(RowOrder::Id);
//! // Same-class pairs at distance 0, others at 1: a perfect run.
//! let m = DistMatrix::from_fn(6, |i, j| (labels.class_of[i] != labels.class_of[j]) as u8 as f64);
//! let ev = evaluate(&m, &labels.class_of, &labels.class_names);
//! assert_eq!(ev.micro.unwrap().ft, 1.0);
//! ```
//!
//! Conventions, and where they come from:
//! - rows follow the SHREC convention by default (row k = the model with the k-th smallest id,
//!   [`RowOrder::Id`]); [`RowOrder::Cla`] is psbTable's (rows in `.cla` order);
//! - ties rank by lower row index and the query is left out of its own list (psbTable);
//! - classes of two or fewer models and the class `misc` are not averaged (psbTable);
//! - PR samples below a query's first recall point (1/(|C|-1)) are undefined and skipped in
//!   averages (psbPlot); `results.json` writes them as `null`;
//! - charts use an embedded Noto Sans (crate `ttf-noto-sans`, Apache-2.0), never system fonts.
//!
//! Modules: [`cla`] (the `.cla` format), [`matrix`] (matrix files), [`order`] (which row is which
//! model), [`measures`] (the five measures), [`pr`] (PR curves), [`report`] (tables and
//! `results.json`), [`plots`] (charts), [`dataset`] (a database folder and its classification).

pub mod cla;
pub mod dataset;
pub mod error;
pub mod matrix;
pub mod measures;
pub mod order;
pub mod plots;
pub mod pr;
pub mod report;

pub use cla::{ClassEntry, Classification};
pub use dataset::Dataset;
pub use error::{EvalError, Result};
pub use matrix::{DistMatrix, MatrixFormat};
pub use measures::{
    evaluate, try_evaluate, Averaging, ClassResult, Evaluation, Measures, ModelResult,
};
pub use order::{Labels, RowOrder};
pub use report::{write_outputs, write_outputs_with};

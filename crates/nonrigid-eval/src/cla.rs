//! The Princeton Shape Benchmark classification format (`.cla`), as read by psbTable and
//! psbPlot (Shilane, Min, Kazhdan, Funkhouser, "The Princeton Shape Benchmark", SMI 2004):
//!
//! ```text
//! PSB 1
//! <numClasses> <numModels>
//!
//! <name> <parent> <count>
//! <model id>          (count lines)
//! ```
//!
//! Blank lines may appear anywhere. Hand-written: the format is a dozen lines of grammar and no
//! crate parses it; this parser is strict (counts must agree, no model twice, no stray tokens)
//! because a silently misread `.cla` gives plausible but wrong scores.

use crate::error::{write_atomic, EvalError, Result};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// One class of a classification.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClassEntry {
    /// Class name (no whitespace).
    pub name: String,
    /// Parent class name (`0` for a top-level class).
    pub parent: String,
    /// Model ids, in the order the file lists them.
    pub models: Vec<String>,
}

/// A whole `.cla` file: classes in file order.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Classification {
    /// The classes, in file order.
    pub classes: Vec<ClassEntry>,
}

fn cla_err(path: &Path, line: usize, reason: impl Into<String>) -> EvalError {
    EvalError::Cla {
        path: path.to_path_buf(),
        line,
        reason: reason.into(),
    }
}

fn parse_count(tok: &str, what: &str, path: &Path, line: usize) -> Result<usize> {
    tok.parse::<usize>().map_err(|_| {
        cla_err(
            path,
            line,
            format!("{what} must be a non-negative integer, found '{tok}'"),
        )
    })
}

impl Classification {
    /// Parses `.cla` text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Classification> {
        // Non-blank lines with their 1-based numbers.
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.split_whitespace().collect::<Vec<_>>()))
            .filter(|(_, t)| !t.is_empty());

        let (ln, head) = lines
            .next()
            .ok_or_else(|| cla_err(path, 0, "empty file (expected 'PSB 1')"))?;
        if head.len() != 2 || head[0] != "PSB" {
            return Err(cla_err(
                path,
                ln,
                format!("expected 'PSB <version>', found '{}'", head.join(" ")),
            ));
        }
        let (ln, counts) = lines
            .next()
            .ok_or_else(|| cla_err(path, ln, "file ends before '<numClasses> <numModels>'"))?;
        if counts.len() != 2 {
            return Err(cla_err(
                path,
                ln,
                format!(
                    "expected '<numClasses> <numModels>', found {} tokens",
                    counts.len()
                ),
            ));
        }
        let num_classes = parse_count(counts[0], "numClasses", path, ln)?;
        let num_models = parse_count(counts[1], "numModels", path, ln)?;

        let mut classes = Vec::with_capacity(num_classes);
        let mut seen_model: HashMap<String, usize> = HashMap::new();
        let mut seen_class: HashMap<String, usize> = HashMap::new();
        let mut last_line = ln;
        for ci in 0..num_classes {
            let (ln, hdr) = lines.next().ok_or_else(|| {
                cla_err(
                    path,
                    last_line,
                    format!("the header says {num_classes} classes, the file lists {ci}"),
                )
            })?;
            if hdr.len() != 3 {
                return Err(cla_err(
                    path,
                    ln,
                    format!(
                        "expected a class line '<name> <parent> <count>', found '{}'",
                        hdr.join(" ")
                    ),
                ));
            }
            let name = hdr[0].to_string();
            if let Some(prev) = seen_class.insert(name.clone(), ln) {
                return Err(cla_err(
                    path,
                    ln,
                    format!("class '{name}' listed twice (first on line {prev})"),
                ));
            }
            let count = parse_count(hdr[2], "class count", path, ln)?;
            let mut models = Vec::with_capacity(count);
            last_line = ln;
            for k in 0..count {
                let (ln, toks) = lines.next().ok_or_else(|| {
                    cla_err(
                        path,
                        last_line,
                        format!("class '{name}' declares {count} models, the file ends after {k}"),
                    )
                })?;
                if toks.len() != 1 {
                    return Err(cla_err(
                        path,
                        ln,
                        format!(
                            "expected one model id of class '{name}' ({k} of {count} read), \
                             found '{}'",
                            toks.join(" ")
                        ),
                    ));
                }
                let id = toks[0].to_string();
                if let Some(prev) = seen_model.insert(id.clone(), ln) {
                    return Err(cla_err(
                        path,
                        ln,
                        format!("model '{id}' listed twice (first on line {prev})"),
                    ));
                }
                models.push(id);
                last_line = ln;
            }
            classes.push(ClassEntry {
                name,
                parent: hdr[1].to_string(),
                models,
            });
        }
        if let Some((ln, toks)) = lines.next() {
            return Err(cla_err(
                path,
                ln,
                format!(
                    "stray tokens after the last of {num_classes} classes: '{}'",
                    toks.join(" ")
                ),
            ));
        }
        let listed = seen_model.len();
        if listed != num_models {
            return Err(cla_err(
                path,
                2,
                format!("the header says {num_models} models, the classes list {listed}"),
            ));
        }
        Ok(Classification { classes })
    }

    /// Reads and parses a `.cla` file.
    pub fn read(path: &Path) -> Result<Classification> {
        let text = std::fs::read_to_string(path).map_err(|e| EvalError::io(path, e))?;
        Classification::parse(&text, path)
    }

    /// The file text, in the layout psbTable reads.
    pub fn to_psb_string(&self) -> String {
        let mut s = format!("PSB 1\n{} {}\n", self.classes.len(), self.num_models());
        for c in &self.classes {
            s.push_str(&format!("\n{} {} {}\n", c.name, c.parent, c.models.len()));
            for m in &c.models {
                s.push_str(m);
                s.push('\n');
            }
        }
        s
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_psb_string().as_bytes())
    }

    /// The total number of models.
    pub fn num_models(&self) -> usize {
        self.classes.iter().map(|c| c.models.len()).sum()
    }

    /// Builds a classification from per-model labels: class `labels[i]` of `class_names` holds
    /// `model_names[i]`; classes in `class_names` order, models in the given order.
    pub fn from_labels(
        model_names: &[String],
        class_names: &[String],
        labels: &[usize],
    ) -> Result<Classification> {
        if model_names.len() != labels.len() {
            return Err(EvalError::Input(format!(
                "{} model names but {} labels",
                model_names.len(),
                labels.len()
            )));
        }
        let bad = |s: &str| s.is_empty() || s.chars().any(char::is_whitespace);
        let mut classes: Vec<ClassEntry> = Vec::with_capacity(class_names.len());
        let mut seen = HashMap::new();
        for (i, n) in class_names.iter().enumerate() {
            if bad(n) {
                return Err(EvalError::Input(format!(
                    "class name '{n}' is empty or has whitespace"
                )));
            }
            if seen.insert(n.as_str(), i).is_some() {
                return Err(EvalError::Input(format!("class '{n}' given twice")));
            }
            classes.push(ClassEntry {
                name: n.clone(),
                parent: "0".into(),
                models: Vec::new(),
            });
        }
        let mut seen_model = HashMap::new();
        for (m, &l) in model_names.iter().zip(labels) {
            if bad(m) {
                return Err(EvalError::Input(format!(
                    "model id '{m}' is empty or has whitespace"
                )));
            }
            if seen_model.insert(m.as_str(), ()).is_some() {
                return Err(EvalError::Input(format!("model '{m}' given twice")));
            }
            let c = classes.get_mut(l).ok_or_else(|| {
                EvalError::Input(format!(
                    "model '{m}' has label {l}, but there are {} classes",
                    class_names.len()
                ))
            })?;
            c.models.push(m.clone());
        }
        Ok(Classification { classes })
    }
}

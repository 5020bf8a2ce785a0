//! The one place errors are turned into a message and an exit code: 2 for bad input (the user's
//! file or arguments are wrong), 1 for anything else.

use std::fmt;

/// An error caused by the user's input (a malformed file, a wrong argument): exit code 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Wraps any displayable error as bad input.
pub fn bad_input(e: impl fmt::Display) -> anyhow::Error {
    anyhow::Error::new(BadInput(e.to_string()))
}

/// The exit code for an error.
pub fn exit_code(err: &anyhow::Error) -> i32 {
    let bad = err.chain().any(|c| {
        c.downcast_ref::<BadInput>().is_some()
            || c.downcast_ref::<nonrigid_mesh::MeshError>()
                .is_some_and(|m| m.is_bad_input())
    });
    if bad {
        2
    } else {
        1
    }
}

/// The message printed after `error: ` (the whole context chain, outermost first).
pub fn message(err: &anyhow::Error) -> String {
    let parts: Vec<String> = err.chain().map(|c| c.to_string()).collect();
    parts.join(": ")
}

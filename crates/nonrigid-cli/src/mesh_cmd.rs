//! `nonrigid mesh info|convert|repair`.

use clap::Subcommand;

/// Mesh subcommands.
#[derive(Subcommand)]
pub enum MeshCommand {
    /// Print a report of mesh files (or every mesh in folders).
    Info {
        /// Mesh files or folders.
        paths: Vec<std::path::PathBuf>,
    },
}

/// Runs a mesh subcommand.
pub fn run(cmd: MeshCommand) -> anyhow::Result<()> {
    match cmd {
        MeshCommand::Info { .. } => anyhow::bail!("not yet implemented"),
    }
}

//! `nonrigid eval`.

/// Arguments of `nonrigid eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Classification file (PSB .cla).
    #[arg(long)]
    cla: std::path::PathBuf,
}

/// Runs `nonrigid eval`.
pub fn run(_args: EvalArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

//! `nonrigid synth`.

/// Arguments of `nonrigid synth`.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// Output folder.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

/// Runs `nonrigid synth`.
pub fn run(_args: SynthArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

//! `nonrigid spectrum` and `nonrigid signature`.

/// Arguments of `nonrigid spectrum`.
#[derive(clap::Args)]
pub struct SpectrumArgs {
    /// The mesh file.
    mesh: std::path::PathBuf,
}

/// Arguments of `nonrigid signature`.
#[derive(clap::Args)]
pub struct SignatureArgs {
    /// The mesh file.
    mesh: std::path::PathBuf,
}

/// Runs `nonrigid spectrum`.
pub fn run_spectrum(_args: SpectrumArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

/// Runs `nonrigid signature`.
pub fn run_signature(_args: SignatureArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

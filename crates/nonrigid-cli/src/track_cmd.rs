//! `nonrigid runs|track|describe|matrix`.

/// Arguments of `nonrigid runs`.
#[derive(clap::Args)]
pub struct RunsArgs {}

/// Arguments of `nonrigid track`.
#[derive(clap::Args)]
pub struct TrackArgs {}

/// Arguments of `nonrigid describe`.
#[derive(clap::Args)]
pub struct DescribeArgs {}

/// Arguments of `nonrigid matrix`.
#[derive(clap::Args)]
pub struct MatrixArgs {}

/// Runs `nonrigid runs`.
pub fn run_runs(_a: RunsArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

/// Runs `nonrigid track`.
pub fn run_track(_a: TrackArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

/// Runs `nonrigid describe`.
pub fn run_describe(_a: DescribeArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

/// Runs `nonrigid matrix`.
pub fn run_matrix(_a: MatrixArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet implemented")
}

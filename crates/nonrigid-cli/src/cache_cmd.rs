//! `nonrigid cache du [DIR]` and `nonrigid cache clean [DIR]`: see and bound the per-mesh cache
//! (eigenpairs, signatures, fitted dictionaries) that `track`, `matrix` and `describe` fill.
//! The listing and cleaning live in `nonrigid_mesh::cache` ([`usage`], [`clean`]); this module
//! parses sizes and durations and prints.

use nonrigid_mesh::cache::{clean, usage, CleanRule};
use std::path::PathBuf;
use std::time::{Duration, SystemTime};

/// The default cache folder (that of `nonrigid track` with its default output).
pub const DEFAULT_DIR: &str = "nonrigid-out/cache";

/// `nonrigid cache` subcommands.
#[derive(clap::Subcommand)]
pub enum CacheCommand {
    /// Entries and size of each kind of cached value, and the total.
    Du {
        /// The cache folder.
        #[arg(default_value = DEFAULT_DIR)]
        dir: PathBuf,
    },
    /// Remove cached entries: all of them, or those of a kind, older than an age, or the oldest
    /// until the rest fits a size.
    Clean {
        /// The cache folder.
        #[arg(default_value = DEFAULT_DIR)]
        dir: PathBuf,
        /// Only this kind (a folder name that `du` lists, e.g. `eigen`).
        #[arg(long)]
        kind: Option<String>,
        /// Remove entries written longer ago than this (`90s`, `30m`, `12h`, `7d`, `2w`).
        #[arg(long, value_parser = parse_duration)]
        older_than: Option<Duration>,
        /// Then remove the oldest entries until the rest totals at most this (`500M`, `2G`,
        /// `1.5GiB`, bytes without a unit; K, M, G, T are powers of 1024).
        #[arg(long, value_parser = parse_size)]
        max_size: Option<u64>,
        /// Say what would be removed without removing it.
        #[arg(long)]
        dry_run: bool,
    },
}

/// Parses `90s`, `30m`, `12h`, `7d`, `2w` (a non-negative number and one unit; fractions allowed).
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .ok_or_else(|| format!("duration {s:?} needs a unit: s, m, h, d or w"))?;
    let (num, unit) = t.split_at(split);
    let x: f64 = num
        .parse()
        .map_err(|_| format!("duration {s:?}: {num:?} is not a number"))?;
    let scale = match unit.trim() {
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        "d" => 86_400.0,
        "w" => 604_800.0,
        u => {
            return Err(format!(
                "duration {s:?}: unknown unit {u:?} (s, m, h, d or w)"
            ))
        }
    };
    Duration::try_from_secs_f64(x * scale).map_err(|e| format!("duration {s:?}: {e}"))
}

/// Parses a size: bytes without a unit, or a number with K, M, G or T (powers of 1024, with an
/// optional `B` or `iB`).
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let x: f64 = num
        .parse()
        .map_err(|_| format!("size {s:?}: {num:?} is not a number"))?;
    let u = unit.trim().to_ascii_uppercase();
    let u = u.strip_suffix("IB").or(u.strip_suffix('B')).unwrap_or(&u);
    let power = match u {
        "" => 0,
        "K" => 1,
        "M" => 2,
        "G" => 3,
        "T" => 4,
        _ => return Err(format!("size {s:?}: unknown unit {unit:?} (K, M, G or T)")),
    };
    let bytes = x * 1024f64.powi(power);
    if !(bytes.is_finite() && bytes < u64::MAX as f64) {
        return Err(format!("size {s:?} is out of range"));
    }
    Ok(bytes.round() as u64)
}

/// `bytes` in the largest binary unit that keeps it at least 1 (`1.5 GiB`).
pub fn human(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut x = bytes as f64;
    let mut i = 0;
    while x >= 1024.0 && i + 1 < units.len() {
        x /= 1024.0;
        i += 1;
    }
    if i == 0 {
        format!("{bytes} B")
    } else {
        format!("{x:.1} {}", units[i])
    }
}

/// Runs a `nonrigid cache` subcommand.
pub fn run(cmd: CacheCommand) -> anyhow::Result<()> {
    match cmd {
        CacheCommand::Du { dir } => {
            let u = usage(&dir).map_err(|e| anyhow::anyhow!("reading {}: {e}", dir.display()))?;
            println!("{:<20} {:>10} {:>12}", "kind", "entries", "size");
            for k in &u {
                println!("{:<20} {:>10} {:>12}", k.kind, k.entries, human(k.bytes));
            }
            let (n, b) = u
                .iter()
                .fold((0, 0), |(n, b), k| (n + k.entries, b + k.bytes));
            println!("{:<20} {:>10} {:>12}", "total", n, human(b));
            Ok(())
        }
        CacheCommand::Clean {
            dir,
            kind,
            older_than,
            max_size,
            dry_run,
        } => {
            let rule = CleanRule {
                kind,
                older_than,
                max_bytes: max_size,
            };
            let r = clean(&dir, &rule, SystemTime::now(), dry_run)
                .map_err(|e| anyhow::anyhow!("cleaning {}: {e}", dir.display()))?;
            println!(
                "{} {} entries ({}); {} entries ({}) kept",
                if dry_run { "would remove" } else { "removed" },
                r.removed,
                human(r.removed_bytes),
                r.kept,
                human(r.kept_bytes)
            );
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations() {
        assert_eq!(parse_duration("90s"), Ok(Duration::from_secs(90)));
        assert_eq!(parse_duration("30m"), Ok(Duration::from_secs(1800)));
        assert_eq!(parse_duration("1.5h"), Ok(Duration::from_secs(5400)));
        assert_eq!(parse_duration("7d"), Ok(Duration::from_secs(7 * 86_400)));
        assert_eq!(parse_duration("2w"), Ok(Duration::from_secs(14 * 86_400)));
        assert!(parse_duration("7").unwrap_err().contains("unit"));
        assert!(parse_duration("7y").unwrap_err().contains("unknown unit"));
        assert!(parse_duration("d").unwrap_err().contains("not a number"));
    }

    #[test]
    fn sizes() {
        assert_eq!(parse_size("1234"), Ok(1234));
        assert_eq!(parse_size("2K"), Ok(2048));
        assert_eq!(parse_size("500M"), Ok(500 << 20));
        assert_eq!(parse_size("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_size("2gb"), Ok(2 << 30));
        assert!(parse_size("3X").unwrap_err().contains("unknown unit"));
        assert!(parse_size("M").unwrap_err().contains("not a number"));
        assert_eq!(human(512), "512 B");
        assert_eq!(human(3 << 29), "1.5 GiB");
    }
}

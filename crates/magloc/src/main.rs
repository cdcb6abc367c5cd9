//! `magloc`: the command-line program.

use clap::Parser;

/// Indoor positioning from a smartphone's own sensors: INS-based pedestrian dead
/// reckoning whose drift is removed by matching the magnetic field against a map.
#[derive(Debug, Parser)]
#[command(name = "magloc", version, about)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    let _cli = Cli::parse();
    Ok(())
}

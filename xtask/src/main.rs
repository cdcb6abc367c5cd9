//! `cargo xtask <task>`: project tasks written in Rust.

use clap::Parser;

/// Project tasks.
#[derive(Debug, Parser)]
#[command(name = "xtask")]
struct Cli {}

fn main() -> anyhow::Result<()> {
    let _cli = Cli::parse();
    Ok(())
}

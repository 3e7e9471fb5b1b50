//! `bondsim merge DIR`: joins the parts that `bondsim run --shard I/N --out DIR` wrote into the
//! table (and, for a Monte Carlo study, the summary and histograms) one whole run writes.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The folder the parts were written into (every part's `--out`).
    dir: PathBuf,
    /// Also write every SVG plot as PNG beside it.
    #[arg(long)]
    png: bool,
}

pub fn run(args: Args) -> ExitCode {
    bondsim::output::png::also_write_png(args.png);
    match bondsim::output::shards::merge(&args.dir) {
        Ok(merged) => {
            for m in merged {
                outln!(
                    "study `{}`: {} parts, {} rows joined; wrote {}",
                    m.study,
                    m.parts,
                    m.rows,
                    m.files
                        .iter()
                        .map(|f| f.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            errln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

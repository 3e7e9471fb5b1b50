//! `bondsim equations MODEL.json [--reduced] [--variant NAME]`: the DAE in the users' names.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    /// Also show the index reduction: aliases removed, equations differentiated, dummy
    /// derivatives and why, the states, and the solving order.
    #[arg(long)]
    reduced: bool,
    /// Build this variant of the model instead of the base.
    #[arg(long)]
    variant: Option<String>,
}

pub fn run(args: Args) -> ExitCode {
    let source = match super::read_model_file(&args.model) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let file = args.model.display().to_string();
    let compiled = bondsim::compile_source(
        super::model_text(&source, &args.model),
        args.variant.as_deref(),
        &[],
    );
    if !compiled.report.items.is_empty() {
        err!("{}", compiled.report.render(&file, &source));
    }
    let Some(p) = compiled.prepared else {
        return ExitCode::from(1);
    };
    out!("{}", bondsim::output::equations::assembled(&p));
    if args.reduced {
        outln!();
        out!("{}", bondsim::output::equations::reduced(&p));
    }
    ExitCode::SUCCESS
}

//! `bondsim explain MODEL.json [--markdown] [--variant NAME]`: the model in three readings.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    /// Markdown tables, for course notes.
    #[arg(long)]
    markdown: bool,
    #[arg(long)]
    variant: Option<String>,
}

pub fn run(args: Args) -> ExitCode {
    let source = match super::read_model_file(&args.model) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let c = bondsim::compile_source(
        super::model_text(&source, &args.model),
        args.variant.as_deref(),
        &[],
    );
    if c.report.has_errors() {
        err!(
            "{}",
            c.report.render(&args.model.display().to_string(), &source)
        );
        return ExitCode::from(1);
    }
    let Some(p) = c.prepared else {
        return ExitCode::from(1);
    };
    out!("{}", bondsim::output::explain::explain(&p, args.markdown));
    ExitCode::SUCCESS
}

//! `bondsim draw MODEL.json --view circuit|impedance|bondgraph|mechanical --svg FILE`: the model
//! as a picture.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, clap::ValueEnum)]
enum ViewArg {
    /// The mobility-analog circuit (mass = capacitor, spring = inductor, damper = resistor).
    Circuit,
    /// The impedance-analog circuit, the mobility circuit's dual (mass = inductor, spring =
    /// capacitor, damper = resistor; elements in parallel there are in series here).
    Impedance,
    /// The bond graph: junctions, half-arrows, causal strokes, derivative causality in red.
    Bondgraph,
    /// The mechanical schematic: masses, springs, dampers, ground hatching.
    Mechanical,
}

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    #[arg(long, value_enum, default_value = "circuit")]
    view: ViewArg,
    /// Where to write the SVG (`-` for standard output).
    #[arg(long)]
    svg: PathBuf,
    /// Also write the picture as PNG beside the SVG (`x.svg` -> `x.png`).
    #[arg(long)]
    png: bool,
    #[arg(long)]
    variant: Option<String>,
    /// Override a top-level parameter: `--set m="5 g"`. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
}

pub fn run(args: Args) -> ExitCode {
    let p = match super::compile_model(&args.model, args.variant.as_deref(), &args.sets) {
        Ok(p) => p,
        Err(code) => return code,
    };
    // Beyond this a ladder is metres wide and no longer a picture anyone reads.
    const MAX_COMPONENTS: usize = 400;
    if p.model.components.len() > MAX_COMPONENTS {
        errln!(
            "error: `{}` has {} components; `draw` makes readable pictures of up to {MAX_COMPONENTS}",
            p.model.name,
            p.model.components.len()
        );
        errln!("  = help: draw a smaller version (`bondsim generate chain --n 5`)");
        return ExitCode::from(1);
    }
    let view = match args.view {
        ViewArg::Circuit => bondsim::output::draw::View::Circuit,
        ViewArg::Impedance => bondsim::output::draw::View::Impedance,
        ViewArg::Bondgraph => bondsim::output::draw::View::BondGraph,
        ViewArg::Mechanical => bondsim::output::draw::View::Mechanical,
    };
    let svg = bondsim::output::draw::draw(&p, view);
    if args.svg.as_os_str() == "-" {
        if args.png {
            errln!("error: --png writes a file beside the SVG; with `--svg -` there is none");
            return ExitCode::from(2);
        }
        out!("{svg}");
        return ExitCode::SUCCESS;
    }
    if args.png && args.svg.extension().is_none_or(|e| e != "svg") {
        errln!(
            "error: --png writes the picture beside the SVG with `.png` for `.svg`; name the SVG `{}.svg`",
            args.svg.display()
        );
        return ExitCode::from(2);
    }
    bondsim::output::png::also_write_png(args.png);
    if let Err(e) = bondsim::output::files::write_svg(&args.svg, &svg) {
        errln!("error: {e}");
        return ExitCode::from(2);
    }
    errln!("wrote {}", args.svg.display());
    if args.png {
        errln!("wrote {}", args.svg.with_extension("png").display());
    }
    ExitCode::SUCCESS
}

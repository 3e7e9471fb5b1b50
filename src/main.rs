fn main() -> std::process::ExitCode {
    bondsim_cli::run()
}

#[path = "cli/mod.rs"]
mod bondsim_cli;

// Compiling a large network allocates and frees millions of small expression nodes; mimalloc
// does that about twice as fast as glibc's allocator (benches/README.md).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    // `bondsim ... | head` closes the pipe early: stop quietly, as Unix tools do, instead of
    // reporting a panic from the print that failed.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.contains("Broken pipe") {
            std::process::exit(141);
        }
        default_hook(info);
    }));
    bondsim_cli::run()
}

#[path = "cli/mod.rs"]
mod bondsim_cli;

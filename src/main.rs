// Compiling a large network allocates and frees millions of small expression nodes; mimalloc
// does that about twice as fast as glibc's allocator (benches/README.md). It is built without
// transparent huge pages (the `no_thp` feature in Cargo.toml): on the VMs measured, faulting in
// 2 MB pages cost 2 to 4 s of system time in a 10^5-mass compile, against 0.5 s with 4 kB pages.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    // `bondsim ... | head` closes the pipe early: stop quietly, as Unix tools do. The CLI's own
    // writes report that as exit 141 without panicking (`cli/out.rs`); this catches a print
    // elsewhere (a dependency's) that would panic on it.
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
    // Expression trees are built and walked recursively, and a node with 10^5 branches sums
    // them in a tree 10^5 deep: more than the main thread's 8 MB of stack. The work runs on a
    // thread whose stack such trees fit (reserved address space; only what is used is touched),
    // and so do the worker threads of sweeps (built by the CLI once it knows `--threads`).
    match std::thread::Builder::new()
        .stack_size(bondsim_cli::STACK)
        .spawn(bondsim_cli::run)
    {
        // A panic was reported by the hook; 101 is Rust's exit code for one.
        Ok(work) => work.join().unwrap_or(std::process::ExitCode::from(101)),
        Err(_) => bondsim_cli::run(),
    }
}

#[path = "cli/mod.rs"]
mod bondsim_cli;

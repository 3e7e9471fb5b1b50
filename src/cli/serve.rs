//! `bondsim serve [MODEL|DIR] [--port N] [--host ADDR]`: the workbench in the browser
//! (`docs/workbench.md`), served from the model's folder until ^C.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// A model file (opened first; its folder is served) or a folder of models.
    #[arg(default_value = ".")]
    path: PathBuf,
    /// The port to listen on; 0 picks a free one. The page's address is the first line printed.
    #[arg(long, default_value_t = 8000)]
    port: u16,
    /// The address to listen on. Anything but loopback lets other machines edit, run and save
    /// the models of the folder.
    #[arg(long, default_value = "127.0.0.1")]
    host: IpAddr,
}

pub fn run(args: Args) -> ExitCode {
    let (folder, open) = if args.path.is_dir() {
        (args.path.clone(), None)
    } else if args.path.is_file() {
        let folder = args
            .path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), PathBuf::from);
        let name = args
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        (folder, name)
    } else {
        errln!(
            "error[E001]: cannot serve {}: no such file or folder",
            args.path.display()
        );
        return ExitCode::from(2);
    };
    let server = match bondsim::serve::Server::bind(bondsim::serve::Config {
        folder: folder.clone(),
        open,
        addr: SocketAddr::new(args.host, args.port),
    }) {
        Ok(s) => s,
        Err(e) => {
            errln!("error: {e}");
            if args.port != 0 {
                errln!("  = help: another port: `--port 0` picks a free one");
            }
            return ExitCode::from(2);
        }
    };
    let url = if args.host.is_unspecified() {
        format!(
            "http://{}/",
            SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), server.addr().port())
        )
    } else {
        server.url()
    };
    outln!("{url}");
    if !args.host.is_loopback() {
        errln!(
            "warning: listening on {}, beyond this machine: anyone who can reach it can read the files of {}, run its models and overwrite them",
            server.addr(),
            folder.display()
        );
    }
    errln!(
        "bondsim: the workbench of {} is at {url} (^C stops it)",
        folder.display()
    );
    server.run();
    ExitCode::SUCCESS
}

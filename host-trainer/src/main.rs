use clap::Parser;

fn main() {
    // `... --json | head` closes the pipe early: end quietly, as Unix tools do, instead of
    // panicking on the next print.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = host_trainer::cli::run(host_trainer::cli::Cli::parse()) {
        let line = host_trainer::train::config::one_line(&format!("{e:#}"));
        eprintln!("error: {line}");
        std::process::exit(host_trainer::exit_code(&e));
    }
}

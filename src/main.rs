//! The `servocell` command line: parse, call the library, print
//! (`src/cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}

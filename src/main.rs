//! The `servocell` command line: parse, call the library, print. The
//! commands live in the library (`src/cli/`, crate-private), so that what
//! only they use need not be public.

fn main() -> std::process::ExitCode {
    servocell::cli_main()
}

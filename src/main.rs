//! The `mrs` command line: parses arguments and hands over to `mrs::cli::run`.

fn main() {
    std::process::exit(mrs::cli::main());
}

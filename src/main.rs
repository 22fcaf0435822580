fn main() -> std::process::ExitCode {
    fsp_cli::run(std::env::args_os())
}

fn main() {
    std::process::exit(neolung::cli::main());
}

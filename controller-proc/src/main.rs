fn main() {
    eprintln!("controller-proc: the real-time controller process arrives with issue 3; run `bench sim` for the offline closed loop");
    std::process::exit(2);
}

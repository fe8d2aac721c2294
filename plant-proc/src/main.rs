fn main() {
    eprintln!("plant-proc: the real-time plant process arrives with issue 3; run `bench sim` for the offline closed loop");
    std::process::exit(2);
}

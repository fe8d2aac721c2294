//! The logger's CSV rows (`logger.csv`, read back by `bench pair` and the
//! chaos storm's books): every line parsed.
#![no_main]
use flexjoint_report::logger_csv::LoggerRow;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for line in text.lines() {
        let _ = LoggerRow::parse(line);
    }
});

//! Trajectory CSV reader: no panic, and every rejection names the file.
#![no_main]
use adacred_fuzz::{assert_names_file, with_file};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    with_file("t.csv", data, |p| {
        if let Err(e) = adacred_synthetic::Dataset::read_csv(p, None) {
            assert_names_file(&e.to_string(), p);
        }
    });
});

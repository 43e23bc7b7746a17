//! The training run config (`adacred train --config`): no panic, and a rejection names the file.
#![no_main]
use adacred_fuzz::{assert_names_file, with_file};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    with_file("run.json", data, |p| {
        if let Err(e) = adacred_model::RunConfig::from_file(p) {
            assert_names_file(&e.to_string(), p);
        }
    });
});

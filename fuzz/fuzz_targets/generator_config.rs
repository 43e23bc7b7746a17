//! Generator config files, JSON and TOML (the first byte picks which).
#![no_main]
use adacred_fuzz::{assert_names_file, with_file};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let name = if first % 2 == 0 { "c.json" } else { "c.toml" };
    with_file(name, rest, |p| {
        if let Err(e) = adacred_synthetic::GeneratorConfig::from_file(p) {
            assert_names_file(&e.to_string(), p);
        }
    });
});

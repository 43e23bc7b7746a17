//! Sweep grid files, TOML and JSON (the first byte picks which).
#![no_main]
use adacred_fuzz::{assert_names_file, with_file};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let name = if first % 2 == 0 { "grid.toml" } else { "grid.json" };
    with_file(name, rest, |p| {
        if let Err(e) = adacred_experiments::sweep::Grid::from_file(p) {
            assert_names_file(&format!("{e:#}"), p);
        }
    });
});

//! Trajectory NPY reader (with a fixed valid columns file for d = 2, m = 1).
#![no_main]
use adacred_fuzz::{assert_names_file, scratch, with_file};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    std::fs::write(
        scratch().join("t.columns.json"),
        br#"["episode","t","g0","g1","a0","r"]"#,
    )
    .unwrap();
    with_file("t.npy", data, |p| {
        if let Err(e) = adacred_synthetic::Dataset::read_npy(p, None) {
            assert_names_file(&e.to_string(), p);
        }
    });
});

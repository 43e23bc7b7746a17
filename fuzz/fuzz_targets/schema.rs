//! `--schema` JSON reader and a trajectories CSV read through a fixed schema: no panic, and
//! every rejection names the file.
#![no_main]
use adacred_fuzz::{assert_names_file, with_file};
use adacred_synthetic::{Dataset, Schema};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    with_file("schema.json", data, |p| {
        if let Err(e) = Schema::read(p) {
            assert_names_file(&e.to_string(), p);
        }
    });
    let schema = Schema {
        episode: Some("ep".into()),
        t: None,
        g: vec!["x".into(), "y".into()],
        a: vec![],
        r: "z".into(),
    };
    with_file("own.csv", data, |p| {
        if let Err(e) = Dataset::load_with_schema(p, &schema) {
            assert_names_file(&e.to_string(), p);
        }
    });
});

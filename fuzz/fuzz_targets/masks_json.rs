//! masks.json parser (text in, typed error out).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = std::str::from_utf8(data)
        && let Err(e) = adacred_causal::Masks::from_json(s)
    {
        assert!(!e.to_string().is_empty());
    }
});

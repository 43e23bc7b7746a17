//! A dataset directory whose masks.json, config.json or episodes.json is the input (the other
//! files are a fixed valid trajectory table), read as `recover --data DIR` reads it.
#![no_main]
use adacred_fuzz::{assert_names_file, scratch};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let dir = scratch().join("ds");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("trajectories.csv"),
        "episode,t,g0,g1,a0,r\n0,0,1,2,0,0\n0,1,2,1,1,3\n0,2,0.5,1,0,1\n",
    )
    .unwrap();
    let name = ["masks.json", "config.json", "episodes.json", "weights.json"][first as usize % 4];
    let p = dir.join(name);
    std::fs::write(&p, rest).unwrap();
    if let Err(e) = adacred_synthetic::Dataset::read_dir(&dir) {
        assert_names_file(&e.to_string(), &p);
    }
});

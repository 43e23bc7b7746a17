//! `adacred score` estimate readers (Tigramite graph NPY, edges.csv): no panic, and every
//! rejection names the file.
#![no_main]
use adacred_causal::VarNames;
use adacred_experiments::score::{VarOrder, read_edges_csv, read_graph_npy};
use adacred_fuzz::{assert_names_file, with_file};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let names = VarNames::canonical(2, 1);
    with_file("graph.npy", data, |p| {
        let order = VarOrder::canonical_order(&names);
        if let Err(e) = read_graph_npy(p, &order, std::path::Path::new("masks.json")) {
            assert_names_file(&e.to_string(), p);
        }
    });
    with_file("edges.csv", data, |p| {
        if let Err(e) = read_edges_csv(p, &names) {
            assert_names_file(&e.to_string(), p);
        }
    });
});

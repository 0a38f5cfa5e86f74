//! The worked example examples/double_well.rs (a new dissipative model written against the
//! public API: its IFT and S(t) >= 0 gates pass, the IFT with Lambda dropped fails) is
//! compiled into this test and run, so `cargo test` keeps it working.

#[path = "../examples/double_well.rs"]
mod double_well;

/// The example's gates decide as it asserts (it panics otherwise).
#[test]
fn double_well_example_passes_its_gates() {
    double_well::main();
}

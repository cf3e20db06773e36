//! Link `torpa` as a position-dependent executable: a PIE's thousands of relative
//! relocations (vtables, string tables of polars and clap) are applied by the dynamic loader
//! at every start, a tenth of a `torpa simulate` (issue 22, item 5); without PIE the linker
//! resolves them once. Only on Linux with GNU-style linkers; `torpa-etl`, the tests and the
//! benchmarks keep the default.
fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let env = std::env::var("CARGO_CFG_TARGET_ENV").unwrap_or_default();
    if os == "linux" && env == "gnu" {
        println!("cargo:rustc-link-arg-bin=torpa=-no-pie");
    }
}

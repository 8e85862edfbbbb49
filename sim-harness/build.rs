//! With feature `avr` only: compiles `c/fitl_shim.c` and links libsimavr (Debian:
//! `libsimavr-dev`), for running the real AVR firmware in the loop. Without the feature
//! nothing is built, so the workspace needs no C library.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=c/fitl_shim.c");
    #[cfg(feature = "avr")]
    {
        if !std::path::Path::new("/usr/include/simavr/sim_avr.h").exists() {
            panic!("feature `avr` needs libsimavr's headers: `apt-get install libsimavr-dev`");
        }
        cc::Build::new()
            .file("c/fitl_shim.c")
            .warnings(true)
            .compile("fitl_shim");
        println!("cargo:rustc-link-lib=simavr");
    }
}

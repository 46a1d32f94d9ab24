//! Link flags for the `xtoon` binary.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let env = std::env::var("CARGO_CFG_TARGET_ENV").unwrap_or_default();
    // Packed relative relocations (DT_RELR; glibc 2.36 and binutils 2.38 or newer). The
    // position-independent binary links all of Bevy, whose vtables and statics need about
    // 490,000 relative relocations: as RELA entries that is 11.7 MB which the loader reads
    // at every start, 13 MB of `xtoon analyze`'s resident memory before it reads a mesh; as
    // RELR 88 KB. Older GNU linkers warn about the unknown `-z` keyword and ignore it.
    if os == "linux" && env == "gnu" {
        println!("cargo:rustc-link-arg-bins=-Wl,-z,pack-relative-relocs");
        // Bevy's ~700 type-registration constructors (`inventory`, run before `main`) are
        // placed in `.text.startup`; kept as one output section they are contiguous instead
        // of spread over the 53 MB of code, where each mapped a 64 KiB fault-around window:
        // 12 MB of `xtoon analyze`'s resident code before, 6 MB after.
        println!("cargo:rustc-link-arg-bins=-Wl,-z,keep-text-section-prefix");
    }
}

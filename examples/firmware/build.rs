//! For the firmware target only: put memory.x where cortex-m-rt's link.x finds it and link with
//! link.x (the host build of the library needs neither).
use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    let target = env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumb") {
        let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
        fs::copy("memory.x", out.join("memory.x")).expect("memory.x beside Cargo.toml");
        // cortex-m-rt's `device` feature includes device.x (a device crate's weak handler names):
        // the images' interrupt vectors are all DefaultHandler, so it names none.
        fs::write(out.join("device.x"), "/* no device-specific handler names */\n")
            .expect("OUT_DIR is writable");
        println!("cargo:rustc-link-search={}", out.display());
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
    }
}

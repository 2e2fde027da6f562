//! Build-script helper shared by every crate that links an executable (binaries, tests, benches).
//!
//! `cargo:rustc-link-arg` only reaches the targets of the package whose build script prints it, so
//! each such crate calls [`link_mujoco_rpath`] from its own `build.rs`.

/// Emits an rpath to the MuJoCo library directory named by `MUJOCO_DYNAMIC_LINK_DIR` (set in
/// `.cargo/config.toml`), so the linked executables find `libmujoco.so` without `LD_LIBRARY_PATH`.
pub fn link_mujoco_rpath() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) => {
            let lib = std::path::Path::new(&dir).join("libmujoco.so");
            if !lib.exists() {
                println!("cargo::warning={} is missing: run `bash scripts/setup.sh` first", lib.display());
            }
            println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
        }
        Err(_) => println!(
            "cargo::warning=MUJOCO_DYNAMIC_LINK_DIR is not set; build from the repository root \
             (its .cargo/config.toml sets it) after `bash scripts/setup.sh`"
        ),
    }
}

/// Emits an rpath to libtorch's `lib/` (the `LIBTORCH` directory set in `.cargo/config.toml`), for
/// crates whose executables use tch.
pub fn link_libtorch_rpath() {
    println!("cargo::rerun-if-env-changed=LIBTORCH");
    match std::env::var("LIBTORCH") {
        Ok(dir) => println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}/lib"),
        Err(_) => println!("cargo::warning=LIBTORCH is not set; run `bash scripts/setup.sh` first"),
    }
}

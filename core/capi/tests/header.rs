//! `include/railgreen.h` is what cbindgen makes of the current source.
//!
//! `RAILGREEN_BLESS=1 cargo test -p railgreen-capi --test header` rewrites it.

use std::path::Path;

#[test]
fn header_is_current() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen runs on the crate")
        .write(&mut generated);
    let path = dir.join("include/railgreen.h");
    if std::env::var_os("RAILGREEN_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write include/railgreen.h");
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/railgreen.h is not what cbindgen makes of src/lib.rs: \
         regenerate it with `RAILGREEN_BLESS=1 cargo test -p railgreen-capi --test header`"
    );
}

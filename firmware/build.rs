//! Puts `memory.x` on the linker search path for cortex-m-rt's `link.x`, and
//! embeds the table named by `RAILGREEN_TABLE` (default `tables/small.rgt`):
//! copies it to `OUT_DIR/table.rgt` and writes its shape (N, P, R = 2·H, M)
//! and the step count (`RAILGREEN_STEPS`, default 300) to `OUT_DIR/shape.rs`,
//! with the head cache's refresh period `RAILGREEN_HEAD_REFRESH_MS` (ms, default core's).
//! A table set (`.rgs`) is embedded whole and sets the cfg `railgreen_set`;
//! its shape is its first table's, M the most modes of any, S its speed
//! count, its blend `RAILGREEN_BLEND` (`interpolated`, the default, or
//! `nearest`) and C the head cache that blend needs (P·N·N·H or 0).
use std::{env, fs, path::PathBuf};

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes"))
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=RAILGREEN_TABLE");
    println!("cargo:rerun-if-env-changed=RAILGREEN_STEPS");
    println!("cargo:rerun-if-env-changed=RAILGREEN_HEAD_REFRESH_MS");
    println!("cargo:rerun-if-env-changed=RAILGREEN_BLEND");
    println!("cargo::rustc-check-cfg=cfg(railgreen_set)");
    let table = env::var("RAILGREEN_TABLE").unwrap_or_else(|_| "tables/small.rgt".into());
    println!("cargo:rerun-if-changed={table}");
    let bytes = fs::read(&table).unwrap_or_else(|e| panic!("RAILGREEN_TABLE={table}: {e}"));
    // A table set: the shape of its first table, the most modes of any.
    let is_set = bytes.len() >= 32 && &bytes[..8] == b"RAILGRS\0";
    if is_set {
        assert!(
            env::var_os("CARGO_FEATURE_ESTIMATOR").is_none(),
            "RAILGREEN_TABLE={table}: the estimator build takes a single table (.rgt), not a set"
        );
        println!("cargo:rustc-cfg=railgreen_set");
    }
    let (blend, cached) = match env::var("RAILGREEN_BLEND").as_deref() {
        Ok("interpolated") | Err(_) => ("Interpolated", true),
        Ok("nearest") => ("Nearest", false),
        Ok(other) => panic!("RAILGREEN_BLEND={other}: expected interpolated or nearest"),
    };
    let tables: Vec<&[u8]> = if is_set {
        (0..u32_at(&bytes, 16) as usize)
            .map(|s| {
                let (o, l) = (
                    u32_at(&bytes, 40 + 16 * s) as usize,
                    u32_at(&bytes, 44 + 16 * s) as usize,
                );
                &bytes[o..o + l]
            })
            .collect()
    } else {
        vec![&bytes[..]]
    };
    let first = tables[0];
    assert!(
        first.len() >= 128 && &first[..8] == b"RAILGRN\0",
        "RAILGREEN_TABLE={table}: not a railgreen table or table set"
    );
    let modes = |t: &[u8]| {
        let version = u16::from_le_bytes([t[8], t[9]]);
        if version >= 2 { u32_at(t, 112) } else { 0 }
    };
    let (n, p, h) = (u32_at(first, 16), u32_at(first, 20), u32_at(first, 24));
    let m = tables.iter().map(|t| modes(t)).max().unwrap_or(0);
    let steps: u64 = env::var("RAILGREEN_STEPS")
        .ok()
        .map(|s| s.parse().expect("RAILGREEN_STEPS: a step count"))
        .unwrap_or(300);
    // the head cache's refresh period (ms), or core's default
    let refresh = match env::var("RAILGREEN_HEAD_REFRESH_MS") {
        Ok(ms) => {
            let ms: f64 = ms
                .parse()
                .expect("RAILGREEN_HEAD_REFRESH_MS: a period in ms");
            assert!(
                ms.is_finite() && ms > 0.0,
                "RAILGREEN_HEAD_REFRESH_MS={ms}: expected > 0"
            );
            format!("Some({:e})", ms * 1e-3)
        }
        Err(_) => "None".into(),
    };
    fs::write(out.join("table.rgt"), &bytes).expect("copy table");
    fs::write(
        out.join("shape.rs"),
        format!(
            "/// Loads N of the embedded table.\npub const N: usize = {n};\n\
             /// Stored phases P per sleeper bay.\npub const P: usize = {p};\n\
             /// Ring samples per load, 2·H.\npub const R: usize = {};\n\
             /// Tail modes M of the embedded table.\npub const M: usize = {m};\n\
             /// Steps run.\npub const STEPS: u64 = {steps};\n\
             /// Tables embedded (a table set has several).\npub const S: usize = {};\n\
             /// The head cache's refresh period, s (None: core's default).\n\
             pub const HEAD_REFRESH_S: Option<f64> = {refresh};\n\
             /// A table set's blend.\n\
             pub const BLEND: railgreen_core::SpeedBlend = railgreen_core::SpeedBlend::{blend};\n\
             /// Head cache values of that blend (P·N·N·H, or 0 if it keeps none).\n\
             pub const C: usize = {cache};\n",
            2 * h,
            tables.len(),
            cache = if cached { p * n * n * h } else { 0 },
        ),
    )
    .expect("write shape.rs");
}

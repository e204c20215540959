//! Fuzz target: a wheels file of arbitrary text is an error naming a
//! wheel, or wheels whose f32 values are finite and > 0.
#![no_main]

use libfuzzer_sys::fuzz_target;
use railgreen_precompute::model::wheel::wheels_from_toml_str;

fuzz_target!(|data: &[u8]| {
    let Some((&n, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    match wheels_from_toml_str(text, usize::from(n % 8) + 1) {
        Ok(wheels) => {
            for w in wheels {
                for v in [w.unsprung_mass_kg, w.static_load_n, w.hertz_n_per_m1_5] {
                    assert!(v.is_finite() && v > 0.0, "{w:?}");
                }
            }
        }
        Err(e) => assert!(e.field.is_empty() || e.field.starts_with("wheel"), "{e}"),
    }
});

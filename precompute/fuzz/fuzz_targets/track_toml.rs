//! Fuzz target: a track file of arbitrary text is an error or a track whose
//! every value is within its range and whose static stiffness is physical.
#![no_main]

use libfuzzer_sys::fuzz_target;
use railgreen_precompute::Track;
use railgreen_precompute::model::track::RANGES;
use railgreen_precompute::receptance::{PeriodicTrack, ReceptanceSolver};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(track) = Track::from_toml_str(text) else {
        return;
    };
    for (field, v) in track.values() {
        assert!(v.is_finite(), "{field} = {v}");
        if let Some(r) = RANGES.iter().find(|r| r.field == field) {
            assert!(v == 0.0 && r.zero_ok || (r.lo..=r.hi).contains(&v), "{field} = {v}");
        }
    }
    let p = PeriodicTrack::new(&track);
    if let Ok(g) = p.point(0.0, 0.5 * track.support.d) {
        let k = 1.0 / g.re;
        assert!(k.is_finite() && k > 0.0, "static stiffness {k:e}");
    }
});

//! Fuzz target: a scenario file of arbitrary text is an error naming a
//! scenario key, or a scenario with a finite time step and a finite cost.
#![no_main]

use libfuzzer_sys::fuzz_target;
use railgreen_precompute::Track;
use railgreen_precompute::table::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let track = Track::paper();
    match Scenario::from_toml_str(text, track.support.d) {
        Ok(s) => {
            let dt = s.dt_s().expect("a valid scenario has a time step");
            assert!(dt.is_finite() && dt > 0.0);
            let _ = s.validate_for(&track);
            let cost = s.build_cost_floor(track.support.d).expect("a cost");
            assert!(cost.seconds.is_finite() && cost.bytes.is_finite());
        }
        Err(e) => assert!(e.to_string().len() < 2000),
    }
});

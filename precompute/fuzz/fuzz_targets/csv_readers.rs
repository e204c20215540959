//! Fuzz target: the CSV readers (speed profile, roughness profile and
//! spectrum) on arbitrary text are an error or a profile of finite values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use railgreen_precompute::model::roughness::Roughness;
use railgreen_precompute::run::speed::SpeedProfile;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    match kind % 3 {
        0 => {
            if let Ok(p) = SpeedProfile::from_csv(text) {
                for t in [0.0, 0.5, 1.0, 1e3] {
                    assert!(p.speed_m_per_s(t).is_finite() && p.distance_m(t).is_finite());
                }
            }
        }
        k => {
            let path = std::env::temp_dir().join(format!("rg-fuzz-{}.csv", std::process::id()));
            std::fs::write(&path, text).expect("a temporary file");
            let spec = if k == 1 {
                format!("csv:{}", path.display())
            } else {
                format!("random:spectrum={},seed=1", path.display())
            };
            if let Ok(r) = Roughness::parse(&spec) {
                assert!(r.at_m(0.25).is_finite());
            }
        }
    }
});

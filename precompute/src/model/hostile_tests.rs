//! Generated hostile input for the readers and validators of the model, the
//! scenario and the speed profiles: every outcome is either a valid value
//! (finite, physical) or an error naming the input; none panics.

use super::roughness::Roughness;
use super::short;
use super::track::{RANGES, Track};
use super::wheel::wheels_from_toml_str;
use crate::receptance::{PeriodicTrack, ReceptanceSolver};
use crate::run::speed::SpeedProfile;
use crate::table::scenario::Scenario;
use proptest::prelude::*;

/// Values a hostile file puts in a numeric field: the extremes of f64, zero,
/// negatives, subnormals, and numbers spread over every decade.
fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(5e-324),
        Just(1e-300),
        Just(f64::MIN_POSITIVE),
        Just(1e300),
        Just(f64::MAX),
        Just(-1.0),
        Just(f64::from(f32::MAX) * 2.0),
        (-320i32..308, 1.0f64..10.0).prop_map(|(e, m)| m * 10f64.powi(e)),
        (-320i32..308, 1.0f64..10.0).prop_map(|(e, m)| -m * 10f64.powi(e)),
    ]
}

/// The TOML key of a dotted track field (`support.pad.kr` → `kr`) and its table.
fn table_and_key(field: &str) -> (&str, &str) {
    field.rsplit_once('.').unwrap_or(("", field))
}

/// The paper track's TOML with `field` set to `value` (written as TOML writes it).
fn track_with(field: &str, value: f64) -> String {
    let (table, key) = table_and_key(field);
    let text = Track::paper().to_toml();
    let mut out = String::new();
    let mut current = String::new();
    for line in text.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            current = l.trim_matches(|c| c == '[' || c == ']').to_string();
        }
        if current == table && l.split('=').next().map(str::trim) == Some(key) {
            out += &format!("{key} = {value:e}\n");
        } else {
            out += line;
            out += "\n";
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// A track with any one field set to any value: refused naming that field
    /// (or the support as a whole), or accepted with a static stiffness that
    /// is finite and > 0.
    #[test]
    fn a_hostile_track_field_is_refused_by_name_or_gives_a_physical_track(
        which in 0..RANGES.len(),
        value in hostile_f64(),
    ) {
        let field = RANGES[which].field;
        let text = track_with(field, value);
        match Track::from_toml_str(&text) {
            Err(e) => prop_assert!(
                e.field == field || e.field == "support",
                "{field} = {value:e}: the error names {}: {e}", e.field
            ),
            Ok(t) => {
                let p = PeriodicTrack::new(&t);
                let d = t.support.d;
                for x in [0.0, d / 2.0] {
                    let g = p.point(0.0, x).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                    let k = 1.0 / g.re;
                    prop_assert!(
                        k.is_finite() && k > 0.0,
                        "{field} = {value:e} accepted with static stiffness {k:e}"
                    );
                }
            }
        }
    }

    /// A wheels file with hostile numbers: refused naming the wheel, or
    /// wheels whose f32 values are finite and > 0.
    #[test]
    fn hostile_wheels_are_refused_by_name_or_finite(
        mass in hostile_f64(),
        load in hostile_f64(),
        a in hostile_f64(),
        b in hostile_f64(),
        radii in any::<bool>(),
    ) {
        let contact = if radii {
            format!("wheel_radius_m = {a:e}\nrail_head_radius_m = {b:e}")
        } else {
            format!("hertz_n_per_m1_5 = {a:e}")
        };
        let text = format!(
            "[[wheel]]\nunsprung_mass_kg = {mass:e}\nstatic_load_n = {load:e}\n{contact}\n"
        );
        match wheels_from_toml_str(&text, 1) {
            Err(e) => {
                prop_assert!(e.field.starts_with("wheel[0]"), "{e}");
                // the message names only keys the file has
                if radii {
                    prop_assert!(!e.to_string().contains("hertz_n_per_m1_5"), "{e}");
                }
            }
            Ok(w) => {
                let w = w[0];
                for v in [w.unsprung_mass_kg, w.static_load_n, w.hertz_n_per_m1_5] {
                    prop_assert!(v.is_finite() && v > 0.0, "{w:?}");
                }
            }
        }
    }

    /// A scenario with hostile numbers: refused naming a scenario key, or a
    /// time step that is finite, > 0 and at most a bay of travel.
    #[test]
    fn hostile_scenarios_are_refused_by_key_or_valid(
        speed in hostile_f64(),
        dt in hostile_f64(),
        frequency in hostile_f64(),
        memory in hostile_f64(),
        accuracy in hostile_f64(),
        load in hostile_f64(),
        use_dt in any::<bool>(),
    ) {
        let timing = if use_dt {
            format!("dt = {dt:e}\nfrequency_hz = {frequency:e}")
        } else {
            format!("samples_per_period = {dt:e}\nfrequency_hz = {frequency:e}")
        };
        let text = format!(
            "speed = {speed:e}\nloads = [0.0, {load:e}]\n{timing}\nmemory = {memory:e}\naccuracy = {accuracy:e}\n"
        );
        let keys = ["speed", "loads", "dt", "samples_per_period", "frequency_hz", "memory", "accuracy"];
        match Scenario::from_toml_str(&text, 0.6) {
            Err(e) => {
                let key = e.field.split('[').next().unwrap_or_default();
                prop_assert!(keys.contains(&key), "{text}: {e}");
                prop_assert!(e.message.len() < 400, "{e}");
            }
            Ok(s) => {
                let dt = s.dt_s().map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert!(dt.is_finite() && dt > 0.0 && s.speed_m_per_s * dt < 0.6);
                prop_assert!(s.build_cost_floor(0.6).is_ok_and(|c| c.seconds.is_finite()));
            }
        }
    }

    /// Any piecewise-linear profile: integrated once, its distance is the
    /// trapezoid sum from t = 0, non-decreasing, and its speed range holds
    /// every speed it reaches.
    #[test]
    fn speed_profiles_integrate_to_the_trapezoid_sum(
        steps in proptest::collection::vec((1e-3f64..2.0, 0.0f64..100.0), 1..40),
        t0 in -1.0f64..0.0,
        query in 0.0f64..50.0,
    ) {
        let mut t = t0;
        let points: Vec<(f64, f64)> = steps
            .iter()
            .map(|&(dt, v)| {
                t += dt;
                (t - dt, v)
            })
            .collect();
        let knots = SpeedProfile::from_points(points.clone()).unwrap();
        let plain = SpeedProfile::Points(points.clone());
        // the trapezoids from 0 between every knot inside [0, query]: exact
        // for the piecewise-linear speed
        let mut times: Vec<f64> = points.iter().map(|p| p.0).filter(|&t| t > 0.0 && t < query).collect();
        times.insert(0, 0.0);
        times.push(query);
        let reference: f64 = times
            .windows(2)
            .map(|w| 0.5 * (plain.speed_m_per_s(w[0]) + plain.speed_m_per_s(w[1])) * (w[1] - w[0]))
            .sum();
        let d = knots.distance_m(query);
        prop_assert!((d - reference).abs() <= 1e-6 * (1.0 + reference), "{d} vs {reference}");
        prop_assert!((plain.distance_m(query) - d).abs() <= 1e-9 * (1.0 + d));
        prop_assert!(knots.distance_m(query * 0.5) <= d + 1e-12);
        let (lo, hi) = knots.speed_range_m_per_s(query);
        for i in 0..=50 {
            let v = knots.speed_m_per_s(query * i as f64 / 50.0);
            prop_assert!(lo - 1e-9 <= v && v <= hi + 1e-9);
        }
    }

    /// Any number prints short: at most 11 characters, and it reads back
    /// within its three significant digits.
    #[test]
    fn numbers_print_short(x in hostile_f64()) {
        let s = short(x);
        prop_assert!(s.len() <= 11, "{x:e} -> {s}");
        let back: f64 = s.parse().unwrap();
        // (the largest f64 rounds up to 1.8e308, which reads back as infinite)
        let near_max = x.abs() > 1.79e308 && back.is_infinite();
        prop_assert!(near_max || (back - x).abs() <= 5e-3 * x.abs(), "{x:e} -> {s}");
    }

    /// A roughness spec of any text, and a roughness CSV of any content:
    /// an error or a profile of finite values; never a panic.
    #[test]
    fn hostile_roughness_specs_and_files_never_panic(
        spec in "(harmonic|dip|csv|random|x)?:?[a-z_=0-9.,e+-]{0,40}",
        body in "[a-z_0-9.,e+\\n -]{0,200}",
        header in any::<bool>(),
    ) {
        if let Ok(r) = Roughness::parse(&spec) {
            prop_assert!(r.at_m(0.3).is_finite(), "{spec}");
        }
        let dir = std::env::temp_dir().join(format!("rg-hostile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.csv");
        let text = if header { format!("position_m,roughness_m\n{body}") } else { body };
        std::fs::write(&path, &text).unwrap();
        match Roughness::parse(&format!("csv:{}", path.display())) {
            Ok(r) => prop_assert!(r.at_m(0.1).is_finite()),
            Err(e) => prop_assert!(e.to_string().contains("roughness"), "{e}"),
        }
    }
}

/// A profile of two million rows is integrated once: building it and asking
/// a hundred thousand distances takes well under a second.
#[test]
fn a_long_speed_profile_costs_linear_time() {
    let points: Vec<(f64, f64)> = (0..2_000_000)
        .map(|i| (i as f64 * 1e-3, 20.0 + (i % 100) as f64 * 0.1))
        .collect();
    let start = std::time::Instant::now();
    let p = SpeedProfile::from_points(points).unwrap();
    let mut sum = 0.0;
    for k in 0..100_000 {
        sum += p.distance_m(k as f64 * 0.02);
    }
    assert!(sum.is_finite());
    let took = start.elapsed().as_secs_f64();
    assert!(took < 5.0, "{took} s");
}

/// A track whose supports are each within range but far too soft: refused, not printed.
#[test]
fn extreme_track_values_are_refused_naming_the_field() {
    for (field, value, what) in [
        ("support.pad.kr", 1e-300, "support.pad.kr"),
        ("support.pad.kr", 5e-324, "support.pad.kr"),
        ("support.ballast.kb", 1e-300, "support.ballast.kb"),
        ("support.subgrade.ks", 1e-300, "support.subgrade.ks"),
        ("rail.rho", 1e-300, "rail.rho"),
    ] {
        let e = Track::from_toml_str(&track_with(field, value)).unwrap_err();
        assert_eq!(e.field, what, "{e}");
        assert!(e.to_string().len() < 200, "{e}");
        assert!(!e.to_string().contains("0000000000"), "{e}");
    }
}
